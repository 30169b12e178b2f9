#pragma once
// The pseudo long-range split of the R4D paper (Sec. 5.1), built from KITTI labels.
//
// Distance is the object's z (camera frame, along the optical axis). Targets are objects of the
// target classes at z >= cutoff; references are the other objects of the reference classes at
// 0 < z < cutoff, standing in for LiDAR detections within LiDAR range. DontCare is never either.
// Frames without a target are dropped. With the defaults (40 m; Car, Van, Truck) the standard
// KITTI train split gives the paper's 2,181 images with 4,233 targets.
#include <algorithm>
#include <cmath>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "r4d/core/frame.hpp"
#include "r4d/core/object.hpp"
#include "r4d/io/kitti.hpp"

namespace r4d::data {

struct PseudoLongRangeRule {
    double cutoff = 40.0;  // metres: LiDAR's assumed range
    std::vector<std::string> target_classes{"Car", "Van", "Truck"};
    std::vector<std::string> reference_classes{"Car", "Van", "Truck"};

    void validate() const {
        require(std::isfinite(cutoff) && cutoff > 0, "PseudoLongRangeRule", "cutoff must be a positive distance, got ",
                cutoff);
        require(!target_classes.empty(), "PseudoLongRangeRule", "no target classes");
    }
    bool is_target(const Object3D& o) const {
        return !o.is_dont_care() && o.distance() >= cutoff && contains(target_classes, o.type);
    }
    bool is_reference(const Object3D& o) const {
        return !o.is_dont_care() && o.distance() > 0 && o.distance() < cutoff && contains(reference_classes, o.type);
    }

private:
    static bool contains(const std::vector<std::string>& classes, const std::string& type) {
        return std::find(classes.begin(), classes.end(), type) != classes.end();
    }
};

// One kept frame: what the estimator consumes, and the labels it came from.
struct PseudoLongRangeFrame {
    Frame frame;
    std::vector<Object3D> labels;
};

// The frame of one KITTI image under the rule, or nothing when it has no target.
inline std::optional<Frame> make_pseudo_long_range_frame(std::string id, std::span<const Object3D> labels,
                                                         const Camera& camera, const PseudoLongRangeRule& rule) {
    rule.validate();
    Frame frame;
    frame.id = std::move(id);
    frame.camera = camera;
    for (const Object3D& o : labels) {
        if (rule.is_target(o)) frame.targets.push_back(Target{o.box, o.type, o.distance()});
        else if (rule.is_reference(o))
            frame.references.push_back(Reference{o.box, o.distance(), ReferenceKind::lidar, 1.0, o.type});
    }
    if (frame.targets.empty()) return std::nullopt;
    return frame;
}

// Every kept frame of a KITTI split, in the split's order, each with a size. Images are loaded
// only on request; a frame with an image file takes its width and height from it (the PNG header
// alone when the pixels are not loaded), a frame without one `size_without_image` (KITTI's usual
// 1242 x 375 unless the root's camera says otherwise).
inline std::vector<PseudoLongRangeFrame> build_pseudo_long_range(const kitti::Dataset& dataset,
                                                                 const PseudoLongRangeRule& rule = {},
                                                                 bool load_images = false,
                                                                 io::ImageSize size_without_image = kitti::default_image_size) {
    rule.validate();
    require(size_without_image.width > 0 && size_without_image.height > 0, "data::build_pseudo_long_range",
            "the size of frames without an image must be positive, got ", size_without_image.width, " x ",
            size_without_image.height);
    std::vector<PseudoLongRangeFrame> kept;
    for (kitti::FrameRecord record : dataset) {
        auto frame = make_pseudo_long_range_frame(record.id, record.labels, record.calib.p2, rule);
        if (!frame) continue;
        io::ImageSize size = size_without_image;
        if (load_images && record.has_image()) {
            frame->image = record.load_image();
            size = {frame->image->shape()[1], frame->image->shape()[0]};
        } else if (record.has_image()) {
            size = record.image_size();
        }
        frame->width = static_cast<int>(size.width), frame->height = static_cast<int>(size.height);
        kept.push_back({std::move(*frame), std::move(record.labels)});
    }
    return kept;
}

}  // namespace r4d::data
