#pragma once
// What every target-only baseline shares: its prediction type and the walk over the targets of
// frames, with the checks an estimator makes (graph::validate) and ground truth for training.
#include <cmath>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "r4d/core/frame.hpp"
#include "r4d/graph/graph.hpp"

namespace r4d::baselines {

// One target's predicted distance (metres): what eval::evaluate reads of a baseline.
struct Prediction {
    double distance = 0;
};

// One target with what a baseline may read of it: its box, class and frame size.
struct TargetSample {
    const Target* target = nullptr;
    const Frame* frame = nullptr;
};

// Every target of `frames`, in order. Each frame must pass graph::validate (positive size,
// boxes with area inside the image); with `need_truth` every target needs a finite, positive
// ground-truth distance.
inline std::vector<TargetSample> target_samples(std::span<const Frame* const> frames, bool need_truth,
                                                std::string_view where) {
    std::vector<TargetSample> samples;
    for (const Frame* f : frames) {
        require(f != nullptr, where, "null frame pointer");
        graph::validate(*f);
        for (std::size_t t = 0; t < f->targets.size(); ++t) {
            const Target& target = f->targets[t];
            if (need_truth)
                require(target.distance && std::isfinite(*target.distance) && *target.distance > 0, where, "target ",
                        t, " of frame '", f->id, "' has no finite, positive ground-truth distance");
            samples.push_back({&target, f});
        }
    }
    return samples;
}

inline std::vector<const Frame*> frame_pointers(std::span<const Frame> frames) {
    std::vector<const Frame*> p;
    p.reserve(frames.size());
    for (const Frame& f : frames) p.push_back(&f);
    return p;
}

// Training samples of a fit(): at least one target, all with ground truth.
inline std::vector<TargetSample> training_samples(std::span<const Frame> frames, std::string_view where) {
    const auto pointers = frame_pointers(frames);
    auto samples = target_samples(pointers, true, where);
    require(!samples.empty(), where, "no training target among ", frames.size(), " frame(s)");
    return samples;
}

// Predictions back in the frames' shape: one vector per frame, one entry per target.
template <class Fn>
std::vector<std::vector<Prediction>> per_frame(std::span<const Frame* const> frames,
                                               const std::vector<TargetSample>& samples, Fn&& predict_one) {
    std::vector<std::vector<Prediction>> out(frames.size());
    std::size_t i = 0;
    for (std::size_t f = 0; f < frames.size(); ++f)
        for (std::size_t t = 0; t < frames[f]->targets.size(); ++t) out[f].push_back({predict_one(samples[i++])});
    return out;
}

}  // namespace r4d::baselines
