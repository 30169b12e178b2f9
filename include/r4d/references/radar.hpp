#pragma once
// RadarSource: references from radar returns (accurate range, coarse azimuth, no height), which
// reach far beyond LiDAR's range.
//
// A return at (range r, azimuth a) lies at x = r sin a, z = r cos a; its distance is z. Radar
// gives no box, so one is made from a size prior: an object of the prior's width and height,
// centred on the azimuth, standing on flat ground `camera_height` below the camera (y down: its
// bottom at y = camera_height, its top at camera_height - object_height), its front face at depth
// z. The four corners of that face projected with the camera's P2 give the box, clipped to the
// image; a return whose box leaves no area in the image is dropped, as is one nearer than
// `min_depth` (or behind the camera). With `use_associated_box`, a return that carries a box from
// radar-camera association uses that box instead.
//
// Confidence: a logistic in the cross-section, 1 / (1 + exp(-(rcs - rcs_mid) / rcs_scale)), times
// 1 / (1 + range_sigma / range_sigma_ref): strong, precise returns count most.
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "r4d/core/frame.hpp"
#include "r4d/core/random.hpp"
#include "r4d/references/projection.hpp"
#include "r4d/references/scene.hpp"

namespace r4d {

struct RadarOptions {
    double max_range = 250.0;       // metres: returns farther away are dropped
    double object_width = 1.8;      // size prior (a car), metres
    double object_height = 1.5;
    double camera_height = 1.65;    // nominal height of the camera above a flat road, metres
    double min_depth = 1.0;         // metres
    bool use_associated_box = false;
    double rcs_mid = 5.0, rcs_scale = 3.0;  // dBsm
    double range_sigma_ref = 1.0;           // metres

    void validate() const {
        const char* w = "RadarOptions";
        const auto positive = [&](double v, const char* name) {
            require(std::isfinite(v) && v > 0, w, name, " must be positive and finite, got ", v);
        };
        positive(max_range, "max_range");
        positive(object_width, "object_width");
        positive(object_height, "object_height");
        positive(min_depth, "min_depth");
        positive(rcs_scale, "rcs_scale");
        positive(range_sigma_ref, "range_sigma_ref");
        require(std::isfinite(camera_height), w, "camera_height must be finite, got ", camera_height);
        require(std::isfinite(rcs_mid), w, "rcs_mid must be finite, got ", rcs_mid);
    }
};

class RadarSource {
public:
    using Options = RadarOptions;

    RadarSource() = default;
    explicit RadarSource(Options options) : opt_(options) { opt_.validate(); }
    const Options& options() const { return opt_; }

    // The size-prior box of a return at lateral position x and depth z (unclipped), if in front.
    std::optional<Box2D> prior_box(const Camera& camera, double x, double z) const {
        const double hw = 0.5 * opt_.object_width, bottom = opt_.camera_height, top = bottom - opt_.object_height;
        const Eigen::Vector3d face[4] = {{x - hw, top, z}, {x + hw, top, z}, {x - hw, bottom, z}, {x + hw, bottom, z}};
        return projection::project_points(face, camera, opt_.min_depth);
    }

    double confidence(const RadarMeasurement& m) const {
        const double strength = 1.0 / (1.0 + std::exp(-(m.rcs - opt_.rcs_mid) / opt_.rcs_scale));
        return strength / (1.0 + m.range_sigma / opt_.range_sigma_ref);
    }

    // In the order of scene.radar. Radar knows no class: the type is empty.
    std::vector<Reference> references(const SceneRecord& scene, Rng&) const {
        const std::string where = detail::scene_where(scene, "RadarSource");
        detail::require_image_size(scene, where);
        std::vector<Reference> out;
        for (std::size_t i = 0; i < scene.radar.size(); ++i) {
            const RadarMeasurement& m = scene.radar[i];
            require(std::isfinite(m.range) && std::isfinite(m.azimuth) && std::isfinite(m.range_sigma) &&
                        std::isfinite(m.azimuth_sigma) && std::isfinite(m.rcs),
                    where, "radar return ", i, " has a non-finite range, azimuth, sigma or rcs");
            require(m.range > 0, where, "radar return ", i, " has range ", m.range, " (must be positive)");
            require(m.range_sigma >= 0 && m.azimuth_sigma >= 0, where, "radar return ", i, " has a negative sigma");
            if (m.range > opt_.max_range) continue;
            const double x = m.range * std::sin(m.azimuth), z = m.range * std::cos(m.azimuth);
            if (z < opt_.min_depth) continue;
            const auto raw = opt_.use_associated_box && m.box ? m.box : prior_box(scene.camera, x, z);
            if (!raw) continue;
            const auto box = detail::visible_box(*raw, scene.width, scene.height);
            if (!box) continue;
            out.push_back(Reference{*box, z, ReferenceKind::radar, confidence(m), {}});
        }
        return out;
    }

private:
    Options opt_;
};

}  // namespace r4d
