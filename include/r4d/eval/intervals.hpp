#pragma once
// How well predicted intervals hold the truth: the coverage of the central 80 % and 90 %
// intervals (share of targets whose true distance lies inside), their width, their interval
// (Winkler) score and the calibration curve (expected against observed coverage). The
// post-hoc calibration of a spread, fitted on held-out drives (fit_spread_calibration), and
// the baseline every calibrated spread must beat: the fixed percentage d (1 -/+ k), k fitted on
// the same frames (fit_fixed_percentage). A model's intervals are spread_interval's
// (model/head_io.hpp, spread_interval): Laplace-like in log distance, a scale on each side.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <cstdio>
#include <string>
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
    double score90 = 0;                     // mean interval score of the 90 % interval, metres
    std::vector<CoveragePoint> curve;       // expected 0.05, 0.10, ..., 0.95 (empty for the baseline)
};

// The interval (Winkler) score of a central `coverage` interval for a truth y, metres: its
// length, plus 2 / (1 - coverage) times the distance by which it misses y. Lower is better; it
// rewards narrow intervals only where they still hold the truth (a proper score: Gneiting &
// Raftery 2007, section 6.2).
inline double interval_score(const Interval& iv, double truth, double coverage) {
    const double penalty = 2 / (1 - coverage);
    return iv.high - iv.low + penalty * (std::max(0.0, iv.low - truth) + std::max(0.0, truth - iv.high));
}

// The baseline interval: distance x (1 -/+ k), one k per level for every target.
struct FixedPercentage {
    double half80 = 0, half90 = 0;  // k of the 80 % and the 90 % interval

    Interval interval(double distance, double coverage) const {
        require(coverage == 0.8 || coverage == 0.9, "eval::FixedPercentage", "fitted for 80 % and 90 % only, asked ",
                coverage);
        const double k = coverage == 0.8 ? half80 : half90;
        return {std::max(0.0, distance * (1 - k)), distance * (1 + k)};
    }
};

namespace detail {
inline void check_interval_inputs(std::span<const double> predictions, std::span<const double> truths,
                                  std::size_t spreads, const char* where) {
    require(predictions.size() == truths.size() && spreads == truths.size(), where, "sizes differ: ",
            predictions.size(), " predictions, ", truths.size(), " truths, ", spreads, " spreads");
    require(!truths.empty(), where, "no target to evaluate");
    for (std::size_t i = 0; i < truths.size(); ++i)
        require(std::isfinite(predictions[i]) && predictions[i] > 0 && std::isfinite(truths[i]) && truths[i] > 0, where,
                "target ", i, " needs a positive prediction and truth (got ", predictions[i], ", ", truths[i], ")");
}
inline void check_spreads(std::span<const Spread> spreads, const char* where) {
    for (std::size_t i = 0; i < spreads.size(); ++i)
        require(spreads[i].known() && std::isfinite(spreads[i].below) && std::isfinite(spreads[i].above) &&
                    spreads[i].tail > 0 && std::isfinite(spreads[i].tail),
                where, "target ", i, " needs a positive, finite spread on both sides (got ", spreads[i].below, ", ",
                spreads[i].above, ", tail ", spreads[i].tail, ")");
}

// The split-conformal quantile of scores z: the ceil((n + 1) coverage)-th smallest (the largest
// when that passes n), so that a new score exchangeable with these falls at or below it with
// probability at least `coverage`.
inline double conformal_quantile(std::vector<double> z, double coverage) {
    const double n = static_cast<double>(z.size());
    const auto at = static_cast<std::size_t>(std::min(n, std::ceil((n + 1) * coverage))) - 1;
    std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(at), z.end());
    return z[at];
}

// The metrics of intervals given as interval_of(target, coverage); `curve`: also the
// calibration curve (an interval at every level).
inline IntervalMetrics measure_intervals(std::span<const double> truths,
                                         const std::function<Interval(std::size_t, double)>& interval_of, bool curve) {
    IntervalMetrics m;
    m.count = truths.size();
    const double n = static_cast<double>(m.count);
    const auto covered = [&](double coverage, double* width, double* metres, double* score) {
        double inside = 0, w = 0, length = 0, sc = 0;
        for (std::size_t i = 0; i < truths.size(); ++i) {
            const Interval iv = interval_of(i, coverage);
            inside += iv.low <= truths[i] && truths[i] <= iv.high;
            w += (iv.high - iv.low) / truths[i];
            length += iv.high - iv.low;
            sc += interval_score(iv, truths[i], coverage);
        }
        if (width) *width = w / n;
        if (metres) *metres = length / n;
        if (score) *score = sc / n;
        return inside / n;
    };
    m.coverage80 = covered(0.8, &m.width80, nullptr, nullptr);
    m.coverage90 = covered(0.9, &m.width90, &m.metres90, &m.score90);
    if (curve)
        for (int k = 1; k <= 19; ++k) m.curve.push_back({k * 0.05, covered(k * 0.05, nullptr, nullptr, nullptr)});
    return m;
}
}  // namespace detail

// A model's intervals (spread_interval of each prediction and spread).
inline IntervalMetrics interval_metrics(std::span<const double> predictions, std::span<const double> truths,
                                        std::span<const Spread> spreads) {
    detail::check_interval_inputs(predictions, truths, spreads.size(), "eval::interval_metrics");
    detail::check_spreads(spreads, "eval::interval_metrics");
    return detail::measure_intervals(
        truths, [&](std::size_t i, double c) { return spread_interval(predictions[i], spreads[i], c); }, true);
}

// The baseline's intervals on the same predictions: one fit for every target, or one per target
// (targets pooled over folds, each with its fold's fit).
inline IntervalMetrics interval_metrics(std::span<const double> predictions, std::span<const double> truths,
                                        std::span<const FixedPercentage> baselines) {
    detail::check_interval_inputs(predictions, truths, truths.size(), "eval::interval_metrics (fixed percentage)");
    require(baselines.size() == 1 || baselines.size() == truths.size(), "eval::interval_metrics (fixed percentage)",
            "give one fit or one per target, got ", baselines.size(), " for ", truths.size(), " targets");
    return detail::measure_intervals(
        truths, [&](std::size_t i, double c) { return baselines[baselines.size() == 1 ? 0 : i].interval(predictions[i], c); },
        false);
}
inline IntervalMetrics interval_metrics(std::span<const double> predictions, std::span<const double> truths,
                                        const FixedPercentage& baseline) {
    return interval_metrics(predictions, truths, std::span<const FixedPercentage>(&baseline, 1));
}

// The schema (docs/data.md, "Metrics files"; eval/metrics.hpp for the reading rules):
//   {"count", "coverage80", "coverage90", "width80", "width90", "metres90", "score90",
//    "curve": [[expected, observed], ...]}
template <class Json>
void to_json(Json& j, const IntervalMetrics& m) {
    Json curve = Json::array();
    for (const CoveragePoint& c : m.curve) curve.push_back(Json::array({c.expected, c.observed}));
    j = Json{{"count", m.count},     {"coverage80", m.coverage80}, {"coverage90", m.coverage90},
             {"width80", m.width80}, {"width90", m.width90},       {"metres90", m.metres90},
             {"score90", m.score90}, {"curve", curve}};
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
    m.score90 = detail::json_number(j, "score90", what);
    const Json& curve = detail::json_key(j, "curve", what);
    require(curve.is_array(), what, "key 'curve' must be an array, got ", curve.type_name());
    m.curve.clear();
    for (const Json& p : curve) {
        require(p.is_array() && p.size() == 2 && p[0].is_number() && p[1].is_number(), what,
                "key 'curve' holds ", p.dump(), ", not an [expected, observed] pair");
        m.curve.push_back({p[0].template get<double>(), p[1].template get<double>()});
    }
}

// The fixed-percentage baseline fitted on held-out targets: k of each level, the conformal
// quantile of |prediction - truth| / prediction.
inline FixedPercentage fit_fixed_percentage(std::span<const double> predictions, std::span<const double> truths) {
    detail::check_interval_inputs(predictions, truths, truths.size(), "eval::fit_fixed_percentage");
    std::vector<double> z(truths.size());
    for (std::size_t i = 0; i < z.size(); ++i) z[i] = std::abs(predictions[i] - truths[i]) / predictions[i];
    return {detail::conformal_quantile(z, 0.8), detail::conformal_quantile(z, 0.9)};
}

// The calibration of raw spreads (a head's b, the same on both sides: their mean is used) on
// held-out targets, frames of drives the model never trained on. Each side is fitted on its own, since an interval's
// score is the sum of its sides': for each power of b (1, 1/2, 0) and exponent of the distance
// (0 to 2, steps of 0.05), the factor that puts the 90 % interval's end beyond 95 % of the
// targets on that side (the split-conformal quantile of the log error over the side's scale);
// of those, the one with the lowest interval score on that side. Then the tail: the shape that
// makes the 80 % interval hold 80 % of them too.
inline SpreadCalibration fit_spread_calibration(std::span<const double> predictions, std::span<const double> truths,
                                                std::span<const Spread> raw) {
    const char* where = "eval::fit_spread_calibration";
    detail::check_interval_inputs(predictions, truths, raw.size(), where);
    detail::check_spreads(raw, where);
    const std::size_t n = truths.size();
    const double k90 = std::log(10.0);
    std::vector<double> log_error(n), z(n);
    for (std::size_t i = 0; i < n; ++i) log_error[i] = std::log(truths[i] / predictions[i]);
    // sign -1: the side below (overestimates), +1: above.
    const auto fit_side = [&](double sign) {
        SpreadCalibration::Side best;
        double best_score = std::numeric_limits<double>::infinity();
        for (double power : {1.0, 0.5, 0.0})
            // Exponents from 0 up: of equal scores, the one nearest 0 is kept. None below 0: an
            // error that shrank with the distance would be the pseudo long-range rule's cut at
            // 40 m (a target predicted near it cannot be much overestimated), not the camera's.
            for (int step = 0; step <= 40; ++step) {
                SpreadCalibration::Side side{1, power, step * 0.05};
                for (std::size_t i = 0; i < n; ++i)
                    z[i] = std::max(0.0, sign * log_error[i]) * predictions[i] /
                           (side.scale(predictions[i], raw[i].mean()) * k90);
                side.factor = std::max(detail::conformal_quantile(z, 0.95), 1e-6);  // all 0: keep it positive
                double score = 0;  // the side's share of the 90 % interval score, in log distance
                for (std::size_t i = 0; i < n; ++i) {
                    const double reach = k90 * side.scale(predictions[i], raw[i].mean()) / predictions[i];
                    score += reach + 20 * std::max(0.0, sign * log_error[i] - reach);
                }
                if (score < best_score) best_score = score, best = side;
            }
        return best;
    };
    SpreadCalibration c;
    c.below = fit_side(-1);
    c.above = fit_side(+1);
    // The tail: where the 80 % interval must end, in 90 % half-widths (the 80 % quantile of each
    // target's log error over its side's 90 % reach); the Laplace gives ln 5 / ln 10 = 0.70 and
    // a Gaussian 0.78. Kept within [0.3, 1.5].
    for (std::size_t i = 0; i < n; ++i) {
        const Spread s = c.apply(predictions[i], raw[i].mean());
        z[i] = std::abs(log_error[i]) * predictions[i] / ((log_error[i] < 0 ? s.below : s.above) * k90);
    }
    const double ratio = detail::conformal_quantile(z, 0.8);
    c.tail = std::clamp(std::log(std::max(ratio, 1e-12)) / std::log(std::log(5.0) / k90), 0.3, 1.5);
    return c;
}

// One line for logs and tables: each side's scale over the distance, and the tail.
inline std::string describe(const SpreadCalibration& c) {
    char s[256];
    std::snprintf(s, sizeof s, "below %.3f (b/d)^%.1f (d/50 m)^%.2f, above %.3f (b/d)^%.1f (d/50 m)^%.2f, tail %.2f",
                  c.below.factor, c.below.power, c.below.exponent, c.above.factor, c.above.power, c.above.exponent,
                  c.tail);
    return s;
}

}  // namespace r4d::eval

namespace r4d {
// {"below": {"factor", "power", "exponent"}, "above": {...}, "tail"} (written only: a model file
// keeps its calibration in the head's buffer).
template <class Json>
void to_json(Json& j, const SpreadCalibration& c) {
    const auto side = [](const SpreadCalibration::Side& s) {
        return Json{{"factor", s.factor}, {"power", s.power}, {"exponent", s.exponent}};
    };
    j = Json{{"below", side(c.below)}, {"above", side(c.above)}, {"tail", c.tail}};
}
}  // namespace r4d

