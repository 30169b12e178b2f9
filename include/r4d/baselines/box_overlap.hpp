#pragma once
// Detector-like 2D box noise (core/box_noise.hpp), for measuring how much the KITTI comparison
// leans on exact label boxes (the paper's inputs are given boxes; a detector's are not exact).
//
// How detector-like a fraction is: target_box_overlap gives the mean IoU of the jittered target
// boxes with their label boxes and the share at IoU >= 0.7, the overlap at which KITTI's 2D
// benchmark counts a car detection as a true positive.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <utility>

#include "r4d/core/box_noise.hpp"

namespace r4d::baselines {

inline constexpr double kitti_true_positive_iou = 0.7;  // KITTI 2D detection, cars

struct TargetBoxOverlap {
    std::size_t targets = 0;
    double mean_iou = 1.0;
    double share_at_threshold = 1.0;  // of targets with IoU >= threshold
    double threshold = kitti_true_positive_iou;
};

// How far `noisy` moved the target boxes of `original` (the same frames, targets in the same order).
inline TargetBoxOverlap target_box_overlap(std::span<const Frame> original, std::span<const Frame> noisy,
                                           double threshold = kitti_true_positive_iou) {
    const char* where = "baselines::target_box_overlap";
    require(original.size() == noisy.size(), where, original.size(), " original frames but ", noisy.size(),
            " noisy ones");
    require(std::isfinite(threshold) && threshold >= 0 && threshold <= 1, where, "threshold must be in [0, 1], got ",
            threshold);
    TargetBoxOverlap o;
    o.threshold = threshold;
    double sum = 0;
    std::size_t hits = 0;
    for (std::size_t i = 0; i < original.size(); ++i) {
        const auto& a = original[i].targets;
        const auto& b = noisy[i].targets;
        require(a.size() == b.size(), where, "frame ", i, " ('", original[i].id, "'): ", a.size(),
                " original targets but ", b.size(), " noisy ones");
        for (std::size_t t = 0; t < a.size(); ++t) {
            const double v = iou(a[t].box, b[t].box);
            sum += v;
            hits += v >= threshold;
        }
        o.targets += a.size();
    }
    if (o.targets > 0) {
        o.mean_iou = sum / static_cast<double>(o.targets);
        o.share_at_threshold = static_cast<double>(hits) / static_cast<double>(o.targets);
    }
    return o;
}

}  // namespace r4d::baselines
