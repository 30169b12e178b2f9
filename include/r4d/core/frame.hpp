#pragma once
// Target, Reference and Frame: what an estimator consumes. A target is a box whose distance is
// wanted; a reference is a box whose distance is known (LiDAR, radar, map, ...).
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "r4d/core/box.hpp"
#include "r4d/core/camera.hpp"
#include "r4d/core/tensor.hpp"

namespace r4d {

enum class ReferenceKind : int { lidar = 0, radar = 1, map = 2, other = 3 };
inline constexpr int reference_kind_count = 4;

inline std::string_view to_string(ReferenceKind k) {
    switch (k) {
        case ReferenceKind::lidar: return "lidar";
        case ReferenceKind::radar: return "radar";
        case ReferenceKind::map: return "map";
        case ReferenceKind::other: return "other";
    }
    return "other";
}

struct Target {
    Box2D box;
    std::string type;                 // class name when known ("Car"), else empty
    std::optional<double> distance;   // ground truth, metres (training and evaluation only)
};

struct Reference {
    Box2D box;
    double distance = 0;              // metres, along the optical axis
    ReferenceKind kind = ReferenceKind::lidar;
    double confidence = 1.0;          // 0..1
    std::string type;                 // class name when known
};

struct Frame {
    std::string id;                   // e.g. the KITTI frame id "000123"
    Camera camera;
    int width = 0, height = 0;        // image size in pixels
    std::optional<Image> image;       // {H, W, C} in [0, 1]; absent for geometry-only use
    std::optional<Image> depth;       // {H, W, 1} sparse projected LiDAR depth, metres, 0 = none
    std::vector<Target> targets;
    std::vector<Reference> references;
};

}  // namespace r4d
