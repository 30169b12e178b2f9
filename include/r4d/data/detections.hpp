#pragma once
// A detector's boxes as a frame's targets (`r4d predict --targets`): each box of a target class,
// clipped to the image, that no reference already covers (IoU >= covered_iou: LiDAR sees it),
// its ground truth the distance of the frame's label target it overlaps best (IoU >=
// truth_iou), when one does.
#include <algorithm>
#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "r4d/core/box.hpp"
#include "r4d/core/frame.hpp"
#include "r4d/core/object.hpp"
#include "r4d/data/pseudo_long_range.hpp"

namespace r4d::data {

struct DetectionMatching {
    std::vector<std::string> target_classes = PseudoLongRangeRule{}.target_classes;  // Car, Van, Truck
    double covered_iou = 0.5;  // a reference this close covers the box: not a target
    double truth_iou = 0.5;    // the least overlap with a label target that gives the ground truth
};

struct DetectionTargets {
    std::vector<Target> targets;          // in detection order
    std::vector<std::size_t> detections;  // per target, its index in the detections
};

// The targets of `detections` in `frame` (its references and its label targets, which give the
// ground truth); the frame is not changed: frame.targets = result.targets uses them.
inline DetectionTargets match_detections(const Frame& frame, std::span<const Object3D> detections,
                                         const DetectionMatching& m = {}) {
    DetectionTargets out;
    for (std::size_t i = 0; i < detections.size(); ++i) {
        const Object3D& o = detections[i];
        const Box2D box = o.box.clipped(frame.width, frame.height);
        if (std::find(m.target_classes.begin(), m.target_classes.end(), o.type) == m.target_classes.end() || box.empty())
            continue;
        if (std::any_of(frame.references.begin(), frame.references.end(),
                        [&](const Reference& r) { return iou(r.box, box) >= m.covered_iou; }))
            continue;
        Target t{box, o.type, std::nullopt};
        double best = m.truth_iou;
        for (const Target& label : frame.targets)
            if (const double v = iou(label.box, box); v >= best) best = v, t.distance = label.distance;
        out.targets.push_back(std::move(t));
        out.detections.push_back(i);
    }
    return out;
}

}  // namespace r4d::data
