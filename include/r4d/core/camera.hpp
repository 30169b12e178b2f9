#pragma once
// Camera: KITTI's rectified P2 projection (3x4, pixels from camera coordinates: x right, y down,
// z forward along the optical axis). Distance in r4d is z, the depth along the optical axis.
#include "r4d/core/eigen.hpp"
#include <Eigen/Geometry>

#include <cmath>
#include <string_view>

#include "r4d/core/error.hpp"

namespace r4d {

using Projection = Eigen::Matrix<double, 3, 4>;

class Camera {
public:
    Camera() { P_ << 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0; }
    explicit Camera(const Projection& P, std::string_view where = "Camera") : P_(P) {
        require(P.allFinite(), where, "projection matrix has non-finite entries");
        require(P(0, 0) > 0 && P(1, 1) > 0, where, "focal lengths must be positive, got fx=", P(0, 0),
                " fy=", P(1, 1));
        require(P(2, 2) != 0, where, "projection matrix row 3 must see depth (P[2][2] != 0)");
    }
    // A plain pinhole camera: P = [K | 0].
    static Camera pinhole(double fx, double fy, double cx, double cy) {
        Projection P;
        P << fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0;
        return Camera(P);
    }

    const Projection& P() const { return P_; }
    double fx() const { return P_(0, 0); }
    double fy() const { return P_(1, 1); }
    double cx() const { return P_(0, 2); }
    double cy() const { return P_(1, 2); }

    // Pixel of a 3D point in camera coordinates; the point must lie in front of the camera.
    Eigen::Vector2d project(const Eigen::Vector3d& X) const {
        const Eigen::Vector3d p = P_ * X.homogeneous();
        require(p.z() > 1e-9 && std::isfinite(p.z()), "Camera::project",
                "point (", X.x(), ", ", X.y(), ", ", X.z(), ") is not in front of the camera");
        return p.hnormalized();
    }
    // Depth of a point in the projection's own frame (z plus P's translation term).
    double depth(const Eigen::Vector3d& X) const { return (P_.row(2) * X.homogeneous())(0); }
    // The point at depth z (camera coordinates) on the ray through `pixel`: project() of it is
    // the pixel. What a KITTI location holds for a predicted distance (r4d predict writes it for
    // the box's centre).
    Eigen::Vector3d point_at_depth(const Eigen::Vector2d& pixel, double z) const {
        const Projection& P = P_;
        if (P(0, 1) == 0 && P(1, 0) == 0 && P(2, 0) == 0 && P(2, 1) == 0 && P(2, 2) == 1) {  // KITTI's rectified P
            const double w = z + P(2, 3);
            return {(pixel.x() * w - P(0, 2) * z - P(0, 3)) / P(0, 0), (pixel.y() * w - P(1, 2) * z - P(1, 3)) / P(1, 1), z};
        }
        // rows r of P: (P_r0 - u P_20) x + (P_r1 - u P_21) y = u (P_22 z + P_23) - P_r2 z - P_r3
        // solved by Cramer's rule (Eigen's LU would cost every includer a second of compile time)
        const double w = P(2, 2) * z + P(2, 3);
        double A[2][2], b[2];
        for (int r = 0; r < 2; ++r) {
            const double u = pixel(r);
            A[r][0] = P(r, 0) - u * P(2, 0);
            A[r][1] = P(r, 1) - u * P(2, 1);
            b[r] = u * w - P(r, 2) * z - P(r, 3);
        }
        const double det = A[0][0] * A[1][1] - A[0][1] * A[1][0];
        require(std::isfinite(det) && det != 0, "Camera::point_at_depth", "the projection has no point at depth ", z,
                " on the ray through (", pixel.x(), ", ", pixel.y(), ")");
        return {(b[0] * A[1][1] - A[0][1] * b[1]) / det, (A[0][0] * b[1] - b[0] * A[1][0]) / det, z};
    }

private:
    Projection P_;
};

}  // namespace r4d
