#pragma once
// LidarSource: references from 3D detections (or labels) within LiDAR's effective range.
//
// A detection of a wanted class at 0 < z < range becomes a reference with its image box (clipped
// to the image) and distance z; with noise, z + sigma * N(0, 1) where sigma = absolute +
// relative * z; with dropout, each detection is missed with that probability. The pseudo
// long-range cut of the paper (KITTI labels, 40 m) is this source with its defaults.
#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "r4d/core/frame.hpp"
#include "r4d/core/random.hpp"
#include "r4d/references/scene.hpp"

namespace r4d {

struct LidarOptions {
    double range = 40.0;                                         // metres: keep 0 < z < range
    std::vector<std::string> classes{"Car", "Van", "Truck"};     // empty: every class (never DontCare)
    double noise_absolute = 0.0;                                 // metres
    double noise_relative = 0.0;                                 // share of the distance
    double dropout = 0.0;                                        // probability of a miss
    double min_box_height = 0.0;                                 // pixels, of the clipped box

    void validate() const {
        const char* w = "LidarOptions";
        require(std::isfinite(range) && range > 0, w, "range must be a positive distance, got ", range);
        require(std::isfinite(noise_absolute) && noise_absolute >= 0, w, "noise_absolute must be >= 0, got ",
                noise_absolute);
        require(std::isfinite(noise_relative) && noise_relative >= 0, w, "noise_relative must be >= 0, got ",
                noise_relative);
        require(dropout >= 0 && dropout <= 1, w, "dropout must lie in [0, 1], got ", dropout);
        require(std::isfinite(min_box_height) && min_box_height >= 0, w, "min_box_height must be >= 0, got ",
                min_box_height);
    }
};

class LidarSource {
public:
    using Options = LidarOptions;

    LidarSource() = default;
    explicit LidarSource(Options options) : opt_(std::move(options)) { opt_.validate(); }
    const Options& options() const { return opt_; }

    // In the order of scene.detections. Confidence is the detection's score, 1 for a label.
    std::vector<Reference> references(const SceneRecord& scene, Rng& rng) const {
        const std::string where = detail::scene_where(scene, "LidarSource");
        detail::require_image_size(scene, where);
        std::vector<Reference> out;
        for (std::size_t i = 0; i < scene.detections.size(); ++i) {
            const Object3D& o = scene.detections[i];
            if (o.is_dont_care()) continue;  // KITTI's placeholders, never a reference
            detail::require_valid_object(o, where, "detection", i);
            const double z = o.distance();
            if (!(z > 0 && z < opt_.range) || !detail::has_class(opt_.classes, o.type)) continue;
            const auto box = detail::visible_box(o.box, scene.width, scene.height);
            if (!box || box->height() < opt_.min_box_height) continue;
            if (opt_.dropout > 0 && rng.bernoulli(opt_.dropout)) continue;
            out.push_back(Reference{*box, noisy(z, rng), ReferenceKind::lidar, o.score.value_or(1.0), o.type});
        }
        return out;
    }

private:
    // Truncated at half the true distance, so that a distance stays positive at any sigma.
    double noisy(double z, Rng& rng) const {
        const double sigma = opt_.noise_absolute + opt_.noise_relative * z;
        if (sigma == 0) return z;
        return std::max(z + sigma * rng.normal(), 0.5 * z);
    }

    Options opt_;
};

}  // namespace r4d
