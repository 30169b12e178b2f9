#pragma once
// Evaluation of any predictor over frames with ground truth: the paper's metrics, overall and by
// distance, and the mean latency per target.
#include <chrono>
#include <span>
#include <vector>

#include "r4d/core/frame.hpp"
#include "r4d/eval/metrics.hpp"

namespace r4d::eval {

struct Evaluation {
    Metrics metrics;
    std::vector<DistanceBin> by_distance;
    std::vector<double> predictions, ground_truths;  // per target, in frame order
    double seconds_per_target = 0;
};

// `predictor.predict(frames)` returns, per frame, one prediction per target with a `distance`
// member (r4d::Estimator does; so do the baselines). Frames are fed in batches of `batch` frames
// of one image size.
template <class Predictor>
Evaluation evaluate(Predictor& predictor, std::span<const Frame> frames, int batch = 8,
                    const std::vector<double>& bin_edges = default_bin_edges()) {
    Evaluation e;
    std::vector<const Frame*> chunk;
    double seconds = 0;
    const auto flush = [&] {
        if (chunk.empty()) return;
        const auto t0 = std::chrono::steady_clock::now();
        const auto out = predictor.predict(std::span<const Frame* const>(chunk));
        seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        for (std::size_t f = 0; f < chunk.size(); ++f) {
            require(out[f].size() == chunk[f]->targets.size(), "eval::evaluate", "predictor returned ",
                    out[f].size(), " predictions for ", chunk[f]->targets.size(), " targets of frame '",
                    chunk[f]->id, "'");
            for (std::size_t t = 0; t < out[f].size(); ++t) {
                const auto& gt = chunk[f]->targets[t].distance;
                require(gt.has_value(), "eval::evaluate", "target ", t, " of frame '", chunk[f]->id,
                        "' has no ground truth");
                e.predictions.push_back(out[f][t].distance);
                e.ground_truths.push_back(*gt);
            }
        }
        chunk.clear();
    };
    for (const Frame& f : frames) {
        if (f.targets.empty()) continue;
        if (!chunk.empty() && (static_cast<int>(chunk.size()) >= batch || f.width != chunk.front()->width ||
                               f.height != chunk.front()->height))
            flush();
        chunk.push_back(&f);
    }
    flush();
    e.metrics = compute_metrics(e.predictions, e.ground_truths);
    e.by_distance = metrics_by_distance(e.predictions, e.ground_truths, bin_edges);
    e.seconds_per_target = seconds / static_cast<double>(e.predictions.size());
    return e;
}

}  // namespace r4d::eval
