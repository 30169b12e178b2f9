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

private:
    Projection P_;
};

}  // namespace r4d
