#pragma once
// Object3D: one KITTI object label (label_2 line): class, truncation, occlusion, observation
// angle, 2D box, 3D dimensions (h, w, l in metres), location of the bottom centre in camera
// coordinates (x, y, z), rotation around the camera's y axis, optional detection score.
#include <Eigen/Core>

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

}  // namespace r4d
