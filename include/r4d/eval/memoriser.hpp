#pragma once
// A leak detector for evaluation splits: a 1-nearest-neighbour memoriser that predicts each
// evaluation target's distance as that of the training target whose box looks most alike
// (1/h, 1/w, centre, h, w in pixels, class). It learns nothing that transfers between drives, so
// its score is high only when the evaluation side holds near-duplicates of training frames: on
// KITTI's pseudo long-range targets it reaches ~84 % "< 10 %" on an every-5th-id split but
// ~50-65 % on drive-disjoint ones. A split whose memoriser score is far above the
// drive-disjoint level is leaking.
#include <array>
#include <limits>
#include <span>
#include <vector>

#include "r4d/core/frame.hpp"
#include "r4d/eval/metrics.hpp"
#include "r4d/graph/graph.hpp"

namespace r4d::eval {

namespace detail {
inline std::array<double, 8> memoriser_features(const Target& t) {
    const Box2D& b = t.box;
    const int c = graph::object_class(t.type);
    return {1.0 / b.height(), 1.0 / b.width(), b.center_x(), b.center_y(), b.height(), b.width(),
            c == graph::object_class("Van") ? 1.0 : 0.0, c == graph::object_class("Truck") ? 1.0 : 0.0};
}
}  // namespace detail

// The memoriser's metrics on `eval_frames`, remembering the targets of `train_frames`.
inline Metrics memoriser_metrics(std::span<const Frame> train_frames, std::span<const Frame> eval_frames) {
    std::vector<std::array<double, 8>> x;
    std::vector<double> d;
    for (const Frame& f : train_frames)
        for (const Target& t : f.targets)
            if (t.distance) x.push_back(detail::memoriser_features(t)), d.push_back(*t.distance);
    require(!x.empty(), "eval::memoriser_metrics", "no training target with a distance");
    std::vector<double> predictions, truths;
    for (const Frame& f : eval_frames)
        for (const Target& t : f.targets) {
            if (!t.distance) continue;
            const auto q = detail::memoriser_features(t);
            double best = std::numeric_limits<double>::infinity();
            std::size_t arg = 0;
            for (std::size_t i = 0; i < x.size(); ++i) {
                double s = 0;
                for (std::size_t k = 0; k < q.size(); ++k) s += (x[i][k] - q[k]) * (x[i][k] - q[k]);
                if (s < best) best = s, arg = i;
            }
            predictions.push_back(d[arg]);
            truths.push_back(*t.distance);
        }
    return compute_metrics(predictions, truths);
}

}  // namespace r4d::eval
