#pragma once
// Evaluation of any predictor over frames with ground truth: the paper's metrics, overall and by
// distance, the intervals' coverage and width when the predictor gives a spread (an estimator
// with an uncertainty head), and the mean latency per target.
#include <algorithm>
#include <chrono>
#include <optional>
#include <span>
#include <vector>

#include "r4d/core/frame.hpp"
#include "r4d/eval/intervals.hpp"
#include "r4d/eval/metrics.hpp"

namespace r4d::eval {

struct Evaluation {
    Metrics metrics;
    std::vector<DistanceBin> by_distance;
    std::vector<double> predictions, ground_truths;  // per target, in frame order
    std::vector<Spread> spreads;  // per target, when every prediction has one; else empty
    std::optional<IntervalMetrics> intervals;  // with spreads
    double seconds_per_target = 0;
    std::vector<std::optional<IntervalMetrics>> intervals_by_distance;  // with spreads: by_distance's bins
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
                if constexpr (requires { out[f][t].spread; }) e.spreads.push_back(out[f][t].spread);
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
    if (std::any_of(e.spreads.begin(), e.spreads.end(), [](const Spread& s) { return !s.known(); })) e.spreads.clear();
    if (!e.spreads.empty()) {
        e.intervals = interval_metrics(e.predictions, e.ground_truths, e.spreads);
        for (const DistanceBin& b : e.by_distance) {
            std::vector<double> p, t;
            std::vector<Spread> s;
            for (std::size_t i = 0; i < e.ground_truths.size(); ++i)
                if (e.ground_truths[i] >= b.lo && e.ground_truths[i] < b.hi)
                    p.push_back(e.predictions[i]), t.push_back(e.ground_truths[i]), s.push_back(e.spreads[i]);
            e.intervals_by_distance.push_back(t.empty() ? std::nullopt : std::optional(interval_metrics(p, t, s)));
        }
    }
    e.seconds_per_target = seconds / static_cast<double>(e.predictions.size());
    return e;
}

// The schema (docs/data.md, "Metrics files"): the metrics' keys (eval/metrics.hpp), then
// "by_distance" (the bins), "intervals" (with spreads), "intervals_by_distance" (with them too:
// one entry per bin, null for an empty one) and "seconds_per_target". The per-target
// predictions, truths and spreads are not written: read back, they are empty.
template <class Json>
void to_json(Json& j, const Evaluation& e) {
    j = Json(e.metrics);
    j["by_distance"] = e.by_distance;
    if (e.intervals) j["intervals"] = *e.intervals;
    if (!e.intervals_by_distance.empty()) {
        Json bins = Json::array();
        for (const auto& b : e.intervals_by_distance) bins.push_back(b ? Json(*b) : Json(nullptr));
        j["intervals_by_distance"] = bins;
    }
    j["seconds_per_target"] = e.seconds_per_target;
}

template <class Json>
void from_json(const Json& j, Evaluation& e) {
    const char* what = "eval::Evaluation (JSON)";
    e = Evaluation{};
    e.metrics = j.template get<Metrics>();
    const Json& bins = detail::json_key(j, "by_distance", what);
    require(bins.is_array(), what, "key 'by_distance' must be an array, got ", bins.type_name());
    for (const Json& b : bins) e.by_distance.push_back(b.template get<DistanceBin>());
    if (const auto it = j.find("intervals"); it != j.end()) e.intervals = it->template get<IntervalMetrics>();
    if (const auto it = j.find("intervals_by_distance"); it != j.end()) {
        require(it->is_array() && it->size() == e.by_distance.size(), what,
                "key 'intervals_by_distance' must be an array of one entry per distance bin");
        for (const Json& b : *it)
            e.intervals_by_distance.push_back(b.is_null() ? std::nullopt : std::optional(b.template get<IntervalMetrics>()));
    }
    e.seconds_per_target = detail::json_number(j, "seconds_per_target", what);
}

// Post-hoc calibration of an estimator's spread on held-out frames (frames of drives it never
// trained on, and never the frames it reports): evaluates the raw spread (the calibration reset)
// and sets fit_spread_calibration's, so that the 90 % intervals cover 90 % of `frames` and the
// 80 % ones 80 %. Returns it.
template <class Est>
SpreadCalibration calibrate_spread(Est& est, std::span<const Frame> frames) {
    require(est.calibrate_spread({}), "eval::calibrate_spread", "the estimator predicts no spread (no uncertainty head)");
    const Evaluation e = evaluate(est, frames);
    require(!e.spreads.empty(), "eval::calibrate_spread", "no spread predicted on these frames");
    const SpreadCalibration c = fit_spread_calibration(e.predictions, e.ground_truths, e.spreads);
    est.calibrate_spread(c);
    return c;
}

}  // namespace r4d::eval
