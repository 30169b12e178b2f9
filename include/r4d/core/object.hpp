#pragma once
// Object3D: one KITTI object label (label_2 line): class, truncation, occlusion, observation
// angle, 2D box, 3D dimensions (h, w, l in metres), location of the bottom centre in camera
// coordinates (x, y, z), rotation around the camera's y axis, optional detection score.
#include "r4d/core/eigen.hpp"

#include <array>
#include <cmath>
#include <optional>
#include <string>

#include "r4d/core/box.hpp"

namespace r4d {

struct Object3D {
    std::string type;       // "Car", "Van", "Truck", "Pedestrian", ..., "DontCare"
    double truncated = 0;   // 0 (not truncated) .. 1 (fully truncated)
    int occluded = 0;       // 0 visible, 1 partly, 2 largely occluded, 3 unknown
    double alpha = 0;       // observation angle, [-pi, pi]
    Box2D box;              // 2D box in the (left colour) image, pixels
    double height = 0, width = 0, length = 0;  // h, w, l in metres
    Eigen::Vector3d location = Eigen::Vector3d::Zero();  // bottom centre, camera coordinates, metres
    double rotation_y = 0;  // around the camera's y axis, [-pi, pi]
    std::optional<double> score;

    bool is_dont_care() const { return type == "DontCare"; }
    // r4d's distance: depth of the object along the optical axis (the label's z).
    double distance() const { return location.z(); }
};

// The 8 corners of a KITTI box (camera frame): `location` is the bottom centre, the box rises by
// h towards -y; length runs along (cos ry, 0, -sin ry), width along (sin ry, 0, cos ry), as in
// KITTI's devkit. Corners 0-3 are the bottom face, 4-7 the top face, in the same order.
inline std::array<Eigen::Vector3d, 8> box_corners(const Object3D& o) {
    const double c = std::cos(o.rotation_y), s = std::sin(o.rotation_y);
    const Eigen::Vector3d along(c, 0, -s), across(s, 0, c), up(0, -1, 0);
    const double hl = 0.5 * o.length, hw = 0.5 * o.width;
    constexpr double signs[4][2] = {{1, 1}, {1, -1}, {-1, -1}, {-1, 1}};
    std::array<Eigen::Vector3d, 8> corners;
    for (int i = 0; i < 4; ++i) {
        corners[i] = o.location + signs[i][0] * hl * along + signs[i][1] * hw * across;
        corners[i + 4] = corners[i] + o.height * up;
    }
    return corners;
}

}  // namespace r4d
