#pragma once
// The R4D paper's seven distance metrics over (prediction d, ground truth d*) pairs:
//   lt5, lt10, lt15  share of pairs with |d - d*| / d* below 5 %, 10 %, 15 % (fractions: 0.725)
//   abs_rel          mean(|d - d*| / d*)
//   sq_rel           mean((d - d*)^2 / d*)
//   rmse             sqrt(mean((d - d*)^2))
//   rmse_log         sqrt(mean((ln d - ln d*)^2))
// and a breakdown by ground-truth distance bins. Distances must be positive and finite: a bad
// prediction is an error, never a NaN in the table.
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "r4d/core/error.hpp"

namespace r4d::eval {

struct Metrics {
    std::size_t count = 0;
    double lt5 = 0, lt10 = 0, lt15 = 0;
    double abs_rel = 0, sq_rel = 0, rmse = 0, rmse_log = 0;
};

// Sums over pairs, added one at a time (a tool can feed it frame by frame).
class MetricsAccumulator {
public:
    void add(double prediction, double ground_truth) {
        require(std::isfinite(prediction) && prediction > 0, "eval::metrics",
                "prediction must be a positive finite distance, got ", prediction, " (pair ", count_, ")");
        require(std::isfinite(ground_truth) && ground_truth > 0, "eval::metrics",
                "ground truth must be a positive finite distance, got ", ground_truth, " (pair ", count_, ")");
        const double error = prediction - ground_truth;
        const double rel = std::abs(error) / ground_truth;
        const double log_error = std::log(prediction) - std::log(ground_truth);
        ++count_;
        lt5_ += rel < 0.05;
        lt10_ += rel < 0.10;
        lt15_ += rel < 0.15;
        abs_rel_ += rel;
        sq_rel_ += error * error / ground_truth;
        sq_ += error * error;
        sq_log_ += log_error * log_error;
    }
    std::size_t count() const { return count_; }

    Metrics result() const {
        require(count_ > 0, "eval::metrics", "no (prediction, ground truth) pairs to evaluate");
        const double n = static_cast<double>(count_);
        return {count_,     lt5_ / n,    lt10_ / n,          lt15_ / n,
                abs_rel_ / n, sq_rel_ / n, std::sqrt(sq_ / n), std::sqrt(sq_log_ / n)};
    }

private:
    std::size_t count_ = 0;
    double lt5_ = 0, lt10_ = 0, lt15_ = 0, abs_rel_ = 0, sq_rel_ = 0, sq_ = 0, sq_log_ = 0;
};

inline void require_same_size(std::size_t predictions, std::size_t ground_truths) {
    require(predictions == ground_truths, "eval::metrics", predictions, " predictions for ", ground_truths,
            " ground truths");
}

inline Metrics compute_metrics(std::span<const double> predictions, std::span<const double> ground_truths) {
    require_same_size(predictions.size(), ground_truths.size());
    MetricsAccumulator acc;
    for (std::size_t i = 0; i < predictions.size(); ++i) acc.add(predictions[i], ground_truths[i]);
    return acc.result();
}

// Ground-truth bin [lo, hi) and its metrics (none when no pair falls in it).
struct DistanceBin {
    double lo = 0, hi = 0;
    std::optional<Metrics> metrics;
};

inline const std::vector<double>& default_bin_edges() {
    static const std::vector<double> edges{0, 40, 50, 60, 70, std::numeric_limits<double>::infinity()};
    return edges;
}

// The bins of the `r4d` command's metrics files and of the Python module's evaluate: finer far out,
// for a user's roots whose targets go beyond 70 m.
inline const std::vector<double>& range_bin_edges() {
    static const std::vector<double> edges{0, 40, 50, 60, 70, 80, 100, 150, std::numeric_limits<double>::infinity()};
    return edges;
}

// Metrics per ground-truth bin; edges are increasing, the last may be infinity. Pairs outside
// [edges.front(), edges.back()) belong to no bin.
inline std::vector<DistanceBin> metrics_by_distance(std::span<const double> predictions,
                                                    std::span<const double> ground_truths,
                                                    std::span<const double> edges = default_bin_edges()) {
    require_same_size(predictions.size(), ground_truths.size());
    require(edges.size() >= 2, "eval::metrics_by_distance", "need at least two bin edges, got ", edges.size());
    for (std::size_t b = 0; b + 1 < edges.size(); ++b)
        require(!std::isnan(edges[b]) && edges[b] < edges[b + 1], "eval::metrics_by_distance",
                "bin edges must increase, got ", edges[b], " then ", edges[b + 1]);
    std::vector<MetricsAccumulator> acc(edges.size() - 1);
    MetricsAccumulator all;  // validates every pair, also those outside the bins
    for (std::size_t i = 0; i < predictions.size(); ++i) {
        all.add(predictions[i], ground_truths[i]);
        for (std::size_t b = 0; b < acc.size(); ++b)
            if (ground_truths[i] >= edges[b] && ground_truths[i] < edges[b + 1]) acc[b].add(predictions[i], ground_truths[i]);
    }
    require(all.count() > 0, "eval::metrics_by_distance", "no (prediction, ground truth) pairs to evaluate");
    std::vector<DistanceBin> bins;
    for (std::size_t b = 0; b < acc.size(); ++b)
        bins.push_back({edges[b], edges[b + 1], acc[b].count() ? std::optional(acc[b].result()) : std::nullopt});
    return bins;
}

// The metrics schema (docs/data.md, "Metrics files"): every command, the trainer's state and the
// reproduction write and read these keys, through these functions only (nlohmann's ADL hooks, so
// json(m) and j.get<Metrics>() work for nlohmann::json and ordered_json alike).
//   Metrics      {"count", "lt5", "lt10", "lt15", "abs_rel", "sq_rel", "rmse", "rmse_log"}
//   DistanceBin  {"lo", "hi" (null for infinity), "count", and the metrics when count > 0}
// Shares are fractions. Reading checks every key: a missing key or a value of the wrong type is
// an r4d::Error that names the key.
namespace detail {

template <class Json>
const Json& json_key(const Json& j, const char* key, const char* what) {
    require(j.is_object(), what, "expected a JSON object, got ", j.type_name());
    const auto it = j.find(key);
    require(it != j.end(), what, "no key '", key, "'");
    return *it;
}
template <class Json>
double json_number(const Json& j, const char* key, const char* what) {
    const Json& v = json_key(j, key, what);
    require(v.is_number(), what, "key '", key, "' must be a number, got ", v.type_name());
    return v.template get<double>();
}
template <class Json>
std::size_t json_count(const Json& j, const char* key, const char* what) {
    const Json& v = json_key(j, key, what);
    require(v.is_number_integer() && v.template get<std::int64_t>() >= 0, what, "key '", key,
            "' must be a count (an integer >= 0), got ", v.dump());
    return v.template get<std::size_t>();
}

}  // namespace detail

template <class Json>
void to_json(Json& j, const Metrics& m) {
    j = Json{{"count", m.count},     {"lt5", m.lt5},       {"lt10", m.lt10}, {"lt15", m.lt15},
             {"abs_rel", m.abs_rel}, {"sq_rel", m.sq_rel}, {"rmse", m.rmse}, {"rmse_log", m.rmse_log}};
}

template <class Json>
void from_json(const Json& j, Metrics& m) {
    const char* what = "eval::Metrics (JSON)";
    m.count = detail::json_count(j, "count", what);
    m.lt5 = detail::json_number(j, "lt5", what);
    m.lt10 = detail::json_number(j, "lt10", what);
    m.lt15 = detail::json_number(j, "lt15", what);
    m.abs_rel = detail::json_number(j, "abs_rel", what);
    m.sq_rel = detail::json_number(j, "sq_rel", what);
    m.rmse = detail::json_number(j, "rmse", what);
    m.rmse_log = detail::json_number(j, "rmse_log", what);
}

template <class Json>
void to_json(Json& j, const DistanceBin& bin) {
    j = bin.metrics ? Json(*bin.metrics) : Json{{"count", 0}};
    j["lo"] = bin.lo;
    j["hi"] = std::isinf(bin.hi) ? Json(nullptr) : Json(bin.hi);
}

template <class Json>
void from_json(const Json& j, DistanceBin& bin) {
    const char* what = "eval::DistanceBin (JSON)";
    bin.lo = detail::json_number(j, "lo", what);
    const Json& hi = detail::json_key(j, "hi", what);
    require(hi.is_null() || hi.is_number(), what, "key 'hi' must be a number or null, got ", hi.type_name());
    bin.hi = hi.is_null() ? std::numeric_limits<double>::infinity() : hi.template get<double>();
    bin.metrics.reset();
    if (detail::json_count(j, "count", what) > 0) bin.metrics = j.template get<Metrics>();
}

}  // namespace r4d::eval
