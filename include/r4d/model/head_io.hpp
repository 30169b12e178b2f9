#pragma once
// What a distance head reads and gives (the DistanceHead contract, model/concepts.hpp): a head owns
// its role, so the estimator loops over heads<...> without knowing their kinds.
#include <algorithm>
#include <cmath>
#include <span>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/graph/graph.hpp"
#include "r4d/nn/pair_rows.hpp"

namespace r4d {

// A distance interval, metres.
struct Interval {
    double low = 0, high = 0;
};

// The half-width, in units of the Laplace scale b, of the central interval that holds
// `coverage` of a Laplace distribution: P(|x - mu| <= k b) = 1 - exp(-k).
inline double laplace_half_width(double coverage) {
    require(coverage > 0 && coverage < 1, "r4d::laplace_half_width", "coverage must be in (0, 1), got ", coverage);
    return -std::log1p(-coverage);
}

// The central `coverage` interval of a Laplace(distance, spread): distance -/+ spread
// ln(1 / (1 - coverage)), its low end at least 0.
inline Interval laplace_interval(double distance, double spread, double coverage) {
    require(spread > 0 && std::isfinite(spread), "r4d::laplace_interval", "the spread must be positive, got ", spread);
    const double half = spread * laplace_half_width(coverage);
    return {std::max(0.0, distance - half), distance + half};
}

// One target's result: the distance and what the heads and the fusion add to it.
struct TargetPrediction {
    double distance = 0;               // metres
    std::vector<int> references;       // indices into the frame's references, in pair order
    std::vector<double> weights;       // fusion weight of each of those references
    std::vector<double> relative;      // d_target - d_ref per reference (with a relative head)
    double spread = 0;                 // metres: the Laplace scale b of the distance's error
                                       // (with an uncertainty head, calibrated; 0 without one)

    // The central interval expected to hold the true distance with probability `coverage`
    // (laplace_interval). Needs an uncertainty head.
    Interval interval(double coverage) const {
        require(spread > 0, "TargetPrediction::interval", "no spread: the estimator has no uncertainty head");
        return laplace_interval(distance, spread, coverage);
    }
};

// A batch as the heads see it. `targets` is the head input of every target, [targets x
// pair_width] = [target embedding | fused reference parts] (zeros in the reference part for a
// target without references); `pairs` the pair embeddings and `weights` the fusion weights
// [pairs x 1], both null when the batch has no pair.
struct HeadInput {
    const graph::Graph& graph;
    const Matrix& targets;
    const nn::PairRows* pairs = nullptr;
    const Matrix* weights = nullptr;
    double distance_scale = graph::default_distance_scale;
};

// Where a head's loss adds the gradient of its input (both zeroed by the estimator first).
struct HeadGrads {
    Matrix& targets;                  // like HeadInput::targets
    nn::PairGrads* pairs = nullptr;   // like HeadInput::pairs; null when the batch has no pair
};

// One head's loss on a batch: the value and the weight it enters the total with.
struct HeadLoss {
    double value = 0;
    double weight = 0;
};

}  // namespace r4d
