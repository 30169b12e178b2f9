#pragma once
// MapSource: references from map landmarks (poles, signs, lane points) whose 3D positions are
// known, projected with the camera. A landmark with a 3D box gives the image box around its
// projected corners; a point (all sizes 0) gives a square of `point_box_size` pixels around its
// projection. Boxes are clipped to the image; a landmark whose box leaves no area there, or with
// a corner nearer than `min_depth` (behind the camera), is dropped. Distance is the z of the
// landmark's location (its bottom centre), as for every r4d object; confidence is 1.
#include <cmath>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "r4d/core/frame.hpp"
#include "r4d/core/random.hpp"
#include "r4d/references/projection.hpp"
#include "r4d/references/scene.hpp"

namespace r4d {

struct MapOptions {
    double max_range = std::numeric_limits<double>::infinity();  // metres, on z
    std::vector<std::string> classes;                             // empty: every class
    double point_box_size = 4.0;                                  // pixels
    double min_depth = 0.5;                                       // metres

    void validate() const {
        const char* w = "MapOptions";
        require(max_range > 0, w, "max_range must be positive, got ", max_range);
        require(std::isfinite(point_box_size) && point_box_size > 0, w, "point_box_size must be positive, got ",
                point_box_size);
        require(std::isfinite(min_depth) && min_depth > 0, w, "min_depth must be positive, got ", min_depth);
    }
};

class MapSource {
public:
    using Options = MapOptions;

    MapSource() = default;
    explicit MapSource(Options options) : opt_(std::move(options)) { opt_.validate(); }
    const Options& options() const { return opt_; }

    // The unclipped image box of one landmark, or nothing when it is (partly) behind the camera.
    std::optional<Box2D> image_box(const Object3D& o, const Camera& camera) const {
        if (o.height > 0 || o.width > 0 || o.length > 0) return projection::project_box(o, camera, opt_.min_depth);
        const auto p = projection::project_points(std::span(&o.location, 1), camera, opt_.min_depth);
        if (!p) return std::nullopt;
        const double h = 0.5 * opt_.point_box_size;
        return Box2D(p->x1() - h, p->y1() - h, p->x1() + h, p->y1() + h);
    }

    // In the order of scene.landmarks.
    std::vector<Reference> references(const SceneRecord& scene, Rng&) const {
        const std::string where = detail::scene_where(scene, "MapSource");
        detail::require_image_size(scene, where);
        std::vector<Reference> out;
        for (std::size_t i = 0; i < scene.landmarks.size(); ++i) {
            const Object3D& o = scene.landmarks[i];
            if (o.is_dont_care()) continue;
            detail::require_valid_object(o, where, "landmark", i);
            if (o.distance() > opt_.max_range || !detail::has_class(opt_.classes, o.type)) continue;
            const auto raw = image_box(o, scene.camera);
            if (!raw) continue;
            const auto box = detail::visible_box(*raw, scene.width, scene.height);
            if (!box) continue;
            out.push_back(Reference{*box, o.distance(), ReferenceKind::map, 1.0, o.type});
        }
        return out;
    }

private:
    Options opt_;
};

}  // namespace r4d
