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

// The half-width, in units of a side's scale, of the central `coverage` interval for tails of
// shape `tail`: ln 10 (ln(1 / (1 - coverage)) / ln 10)^tail. Tail 1 is the Laplace
// (laplace_half_width); below 1 the tails are lighter (the 80 % interval nearer the 90 % one);
// every shape gives ln 10 at 90 %.
inline double half_width(double coverage, double tail) {
    const double k = laplace_half_width(coverage), k90 = std::log(10.0);
    return k90 * std::pow(k / k90, tail);
}

// The scale of a distance's error, metres, on each side of it: the central `coverage` interval is
// [d exp(-k below / d), d exp(k above / d)], k = half_width(coverage, tail), a Laplace-like
// distribution in log distance, with a side for over- and one for underestimates. (A distance
// read from a box's size errs by a share of itself; far targets are more often under- than
// overestimated.) 0 without an uncertainty head.
struct Spread {
    double below = 0, above = 0;
    double tail = 1;

    bool known() const { return below > 0 && above > 0; }
    double mean() const { return (below + above) / 2; }  // metres: one number for reports
    bool operator==(const Spread&) const = default;
};

// The central `coverage` interval around `distance` of spread `s`.
inline Interval spread_interval(double distance, const Spread& s, double coverage) {
    require(distance > 0 && std::isfinite(distance), "r4d::spread_interval", "the distance must be positive, got ",
            distance);
    require(s.known() && std::isfinite(s.below) && std::isfinite(s.above) && s.tail > 0 && std::isfinite(s.tail),
            "r4d::spread_interval", "the spread must be positive on both sides, got ", s.below, " and ", s.above,
            " (tail ", s.tail, ")");
    const double k = half_width(coverage, s.tail);
    return {distance * std::exp(-k * s.below / distance), distance * std::exp(k * s.above / distance)};
}

// The post-hoc calibration of a spread b (metres, as a head predicts it, the same on both sides):
// each side's scale is d factor (b / d)^power (d / 50 m)^exponent, and `tail` the shape. The
// factor fixes the scale a model learned on its training drives (too sure on new ones), the power
// how much of the head's own spread to trust, the exponent the growth with distance the spread
// lacks. The identity (the defaults) leaves b as it is.
struct SpreadCalibration {
    static constexpr double reference_distance = 50;  // metres: the exponent's pivot
    struct Side {
        double factor = 1, power = 1, exponent = 0;
        double scale(double distance, double b) const {
            return distance * factor * std::pow(b / distance, power) *
                   std::pow(distance / reference_distance, exponent);
        }
        bool operator==(const Side&) const = default;
    };
    Side below, above;
    double tail = 1;

    bool operator==(const SpreadCalibration&) const = default;

    Spread apply(double distance, double b) const {
        return {below.scale(distance, b), above.scale(distance, b), tail};
    }
};

// One target's result: the distance and what the heads and the fusion add to it.
struct TargetPrediction {
    double distance = 0;               // metres
    std::vector<int> references;       // indices into the frame's references, in pair order
    std::vector<double> weights;       // fusion weight of each of those references
    std::vector<double> relative;      // d_target - d_ref per reference (with a relative head)
    Spread spread;                     // the scale of the distance's error on each side (with an
                                       // uncertainty head, calibrated; 0 without one)
    double raw_spread = 0;             // the head's own scale before calibration, metres: what a
                                       // Stream carries forward with the estimate, so that the
                                       // calibration (fitted on streamed drives) does not change
                                       // the references it was fitted through

    // The central interval expected to hold the true distance with probability `coverage`
    // (spread_interval). Needs an uncertainty head.
    Interval interval(double coverage) const {
        require(spread.known(), "TargetPrediction::interval", "no spread: the estimator has no uncertainty head");
        return spread_interval(distance, spread, coverage);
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
