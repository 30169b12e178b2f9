#pragma once
// How well predicted intervals hold the truth: the coverage of the central 80 % and 90 %
// intervals (share of targets whose true distance lies inside), their mean width relative to
// the true distance, and the calibration curve (expected against observed coverage). And the
// post-hoc calibration: one factor for every spread, fitted on held-out frames so that the 90 %
// interval covers 90 % of them. Intervals are Laplace(distance, spread) (model/head_io.hpp).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <span>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/eval/metrics.hpp"
#include "r4d/model/head_io.hpp"

namespace r4d::eval {

struct CoveragePoint {
    double expected = 0, observed = 0;
};

struct IntervalMetrics {
    std::size_t count = 0;
    double coverage80 = 0, coverage90 = 0;  // fractions
    double width80 = 0, width90 = 0;        // mean (high - low) / true distance
    double metres90 = 0;                    // mean (high - low) of the 90 % interval, metres
    std::vector<CoveragePoint> curve;       // expected 0.05, 0.10, ..., 0.95
};

namespace detail {
inline void check_interval_inputs(std::span<const double> predictions, std::span<const double> truths,
                                  std::span<const double> spreads, const char* where) {
    require(predictions.size() == truths.size() && spreads.size() == truths.size(), where, "sizes differ: ",
            predictions.size(), " predictions, ", truths.size(), " truths, ", spreads.size(), " spreads");
    require(!truths.empty(), where, "no target to evaluate");
    for (std::size_t i = 0; i < truths.size(); ++i)
        require(std::isfinite(predictions[i]) && std::isfinite(truths[i]) && truths[i] > 0 &&
                    std::isfinite(spreads[i]) && spreads[i] > 0,
                where, "target ", i, " needs a finite prediction, a positive truth and a positive spread (got ",
                predictions[i], ", ", truths[i], ", ", spreads[i], ")");
}
}  // namespace detail

inline IntervalMetrics interval_metrics(std::span<const double> predictions, std::span<const double> truths,
                                        std::span<const double> spreads) {
    detail::check_interval_inputs(predictions, truths, spreads, "eval::interval_metrics");
    IntervalMetrics m;
    m.count = truths.size();
    const double n = static_cast<double>(m.count);
    const auto covered = [&](double coverage, double* width, double* metres) {
        double inside = 0, w = 0, length = 0;
        for (std::size_t i = 0; i < truths.size(); ++i) {
            const Interval iv = laplace_interval(predictions[i], spreads[i], coverage);
            inside += iv.low <= truths[i] && truths[i] <= iv.high;
            w += (iv.high - iv.low) / truths[i];
            length += iv.high - iv.low;
        }
        if (width) *width = w / n;
        if (metres) *metres = length / n;
        return inside / n;
    };
    m.coverage80 = covered(0.8, &m.width80, nullptr);
    m.coverage90 = covered(0.9, &m.width90, &m.metres90);
    for (int k = 1; k <= 19; ++k) m.curve.push_back({k * 0.05, covered(k * 0.05, nullptr, nullptr)});
    return m;
}

// The schema (docs/data.md, "Metrics files"; eval/metrics.hpp for the reading rules):
//   {"count", "coverage80", "coverage90", "width80", "width90", "metres90",
//    "curve": [[expected, observed], ...]}
template <class Json>
void to_json(Json& j, const IntervalMetrics& m) {
    Json curve = Json::array();
    for (const CoveragePoint& c : m.curve) curve.push_back(Json::array({c.expected, c.observed}));
    j = Json{{"count", m.count},     {"coverage80", m.coverage80}, {"coverage90", m.coverage90},
             {"width80", m.width80}, {"width90", m.width90},       {"metres90", m.metres90},
             {"curve", curve}};
}

template <class Json>
void from_json(const Json& j, IntervalMetrics& m) {
    const char* what = "eval::IntervalMetrics (JSON)";
    m.count = detail::json_count(j, "count", what);
    m.coverage80 = detail::json_number(j, "coverage80", what);
    m.coverage90 = detail::json_number(j, "coverage90", what);
    m.width80 = detail::json_number(j, "width80", what);
    m.width90 = detail::json_number(j, "width90", what);
    m.metres90 = detail::json_number(j, "metres90", what);
    const Json& curve = detail::json_key(j, "curve", what);
    require(curve.is_array(), what, "key 'curve' must be an array, got ", curve.type_name());
    m.curve.clear();
    for (const Json& p : curve) {
        require(p.is_array() && p.size() == 2 && p[0].is_number() && p[1].is_number(), what,
                "key 'curve' holds ", p.dump(), ", not an [expected, observed] pair");
        m.curve.push_back({p[0].template get<double>(), p[1].template get<double>()});
    }
}

// The factor f that makes the `coverage` intervals of spread f x spreads cover exactly that share
// of these targets: the `coverage` quantile of |prediction - truth| / (spread k), k the
// interval's half-width in spreads (the smallest f with at least that share inside).
inline double fit_spread_scale(std::span<const double> predictions, std::span<const double> truths,
                               std::span<const double> spreads, double coverage = 0.9) {
    detail::check_interval_inputs(predictions, truths, spreads, "eval::fit_spread_scale");
    const double k = laplace_half_width(coverage);
    std::vector<double> z(truths.size());
    for (std::size_t i = 0; i < z.size(); ++i) z[i] = std::abs(predictions[i] - truths[i]) / (spreads[i] * k);
    const auto at = static_cast<std::size_t>(std::ceil(coverage * static_cast<double>(z.size()))) - 1;
    std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(at), z.end());
    return std::max(z[at], 1e-6);  // all residuals 0: keep the spread positive
}

}  // namespace r4d::eval
