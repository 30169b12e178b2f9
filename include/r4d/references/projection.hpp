#pragma once
// Image boxes of 3D boxes under a camera, for sources that know positions but not boxes.
#include "r4d/core/eigen.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <span>

#include "r4d/core/box.hpp"
#include "r4d/core/camera.hpp"
#include "r4d/core/object.hpp"

// In their own namespace: an Object3D argument would otherwise find them by ADL beside the
// synthetic world's functions of the same purpose.
namespace r4d::projection {

// The unclipped image box around the projections of some points, or nothing when a point lies
// nearer than `min_depth` (behind or at the camera, where a pinhole projection means nothing).
inline std::optional<Box2D> project_points(std::span<const Eigen::Vector3d> points, const Camera& camera,
                                           double min_depth) {
    constexpr double inf = std::numeric_limits<double>::infinity();
    double x1 = inf, y1 = inf, x2 = -inf, y2 = -inf;
    for (const Eigen::Vector3d& p : points) {
        if (!(p.z() >= min_depth && camera.depth(p) > 0)) return std::nullopt;
        const Eigen::Vector2d q = camera.project(p);
        x1 = std::min(x1, q.x()), y1 = std::min(y1, q.y());
        x2 = std::max(x2, q.x()), y2 = std::max(y2, q.y());
    }
    if (points.empty() || !std::isfinite(x1 + y1 + x2 + y2)) return std::nullopt;
    return Box2D(x1, y1, x2, y2, "projection::project_points");
}

inline std::optional<Box2D> project_box(const Object3D& o, const Camera& camera, double min_depth) {
    const auto corners = box_corners(o);
    return project_points(corners, camera, min_depth);
}

}  // namespace r4d::projection
