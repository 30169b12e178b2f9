#pragma once
// Results tables: a method's row (name, evaluation, training time) and a method's summary over
// folds (mean and sample standard deviation of each metric), their JSON (the schema of
// docs/data.md, "Metrics files") and the one markdown renderer every command prints with:
//   markdown_table       one row per method: the seven metrics, targets, train s, ms/target
//   markdown_summary     one row per method: mean +- sd over the folds
//   markdown_evaluation  one evaluation: the metrics, the per-range table and the intervals
// Shares and Abs Rel are printed in %, one decimal; Sq Rel and RMSE two, RMSE log three.
#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <iomanip>
#include <optional>
#include <sstream>
#include <string>
#include <span>
#include <vector>

#include "r4d/eval/evaluate.hpp"

namespace r4d::eval {

struct MethodRow {
    std::string name;
    Evaluation evaluation;
    std::optional<double> train_seconds;  // when the method was trained in this run
};

// {"name", the evaluation's keys (evaluate.hpp), "train_seconds" when trained}.
template <class Json>
void to_json(Json& j, const MethodRow& r) {
    j = Json{{"name", r.name}};
    j.update(Json(r.evaluation));
    if (r.train_seconds) j["train_seconds"] = *r.train_seconds;
}

template <class Json>
void from_json(const Json& j, MethodRow& r) {
    const char* what = "eval::MethodRow (JSON)";
    const Json& name = detail::json_key(j, "name", what);
    require(name.is_string(), what, "key 'name' must be a string, got ", name.type_name());
    r.name = name.template get<std::string>();
    r.evaluation = j.template get<Evaluation>();
    r.train_seconds.reset();
    if (j.contains("train_seconds")) r.train_seconds = detail::json_number(j, "train_seconds", what);
}

// A method over folds: each metric's mean and sample standard deviation (0 for one fold). Both
// carry the targets of all the folds as their count.
struct MetricsSummary {
    std::string name;
    Metrics mean, sd;
    std::size_t folds = 0;
};

inline MetricsSummary summarise(std::string name, std::span<const Metrics> per_fold) {
    MetricsSummary s{std::move(name), {}, {}, per_fold.size()};
    const auto fields = [](Metrics& m) {
        return std::array<double*, 7>{&m.lt5, &m.lt10, &m.lt15, &m.abs_rel, &m.sq_rel, &m.rmse, &m.rmse_log};
    };
    const double n = static_cast<double>(per_fold.size());
    for (Metrics m : per_fold) {
        s.mean.count += m.count;
        for (std::size_t k = 0; k < 7; ++k) *fields(s.mean)[k] += *fields(m)[k] / n;
    }
    if (per_fold.size() > 1)
        for (Metrics m : per_fold)
            for (std::size_t k = 0; k < 7; ++k) {
                const double d = *fields(m)[k] - *fields(s.mean)[k];
                *fields(s.sd)[k] += d * d / (n - 1);
            }
    for (double* v : fields(s.sd)) *v = std::sqrt(*v);
    s.sd.count = s.mean.count;
    return s;
}

// {"name", "folds", "mean": metrics, "sd": metrics}.
template <class Json>
void to_json(Json& j, const MetricsSummary& s) {
    j = Json{{"name", s.name}, {"folds", s.folds}, {"mean", s.mean}, {"sd", s.sd}};
}

template <class Json>
void from_json(const Json& j, MetricsSummary& s) {
    const char* what = "eval::MetricsSummary (JSON)";
    const Json& name = detail::json_key(j, "name", what);
    require(name.is_string(), what, "key 'name' must be a string, got ", name.type_name());
    s.name = name.template get<std::string>();
    s.folds = detail::json_count(j, "folds", what);
    s.mean = detail::json_key(j, "mean", what).template get<Metrics>();
    s.sd = detail::json_key(j, "sd", what).template get<Metrics>();
}

inline std::string markdown_table(const std::string& title, std::span<const MethodRow> rows) {
    std::ostringstream os;
    os.setf(std::ios::fixed);
    os << "### " << title << "\n\n| method | <5% | <10% | <15% | Abs Rel | Sq Rel | RMSE | RMSE log | targets | train s | ms/target |\n"
       << "|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const MethodRow& r : rows) {
        const Metrics& m = r.evaluation.metrics;
        os.precision(1);
        os << "| " << r.name << " | " << 100 * m.lt5 << " | " << 100 * m.lt10 << " | " << 100 * m.lt15 << " | "
           << 100 * m.abs_rel << " | ";
        os.precision(2);
        os << m.sq_rel << " | " << m.rmse << " | ";
        os.precision(3);
        os << m.rmse_log << " | " << m.count << " | ";
        os.precision(1);
        if (r.train_seconds) os << *r.train_seconds;
        os << " | ";
        os.precision(3);
        os << r.evaluation.seconds_per_target * 1e3 << " |\n";
    }
    os << "\n(shares and Abs Rel in %)\n\n";
    return os.str();
}

inline std::string markdown_summary(const std::string& title, std::span<const MetricsSummary> rows) {
    std::ostringstream os;
    os.setf(std::ios::fixed);
    os << "### " << title << "\n\n| method | <5% | <10% | <15% | Abs Rel | Sq Rel | RMSE | RMSE log |\n"
       << "|---|---|---|---|---|---|---|---|\n";
    for (const MetricsSummary& m : rows) {
        const auto pm = [&](double mean, double sd, double scale, int digits) {
            os.precision(digits);
            os << scale * mean << " +- " << scale * sd << " | ";
        };
        os << "| " << m.name << " | ";
        pm(m.mean.lt5, m.sd.lt5, 100, 1);
        pm(m.mean.lt10, m.sd.lt10, 100, 1);
        pm(m.mean.lt15, m.sd.lt15, 100, 1);
        pm(m.mean.abs_rel, m.sd.abs_rel, 100, 1);
        pm(m.mean.sq_rel, m.sd.sq_rel, 1, 2);
        pm(m.mean.rmse, m.sd.rmse, 1, 2);
        pm(m.mean.rmse_log, m.sd.rmse_log, 1, 3);
        os << "\n";
    }
    os << "\n(shares and Abs Rel in %)\n\n";
    return os.str();
}

namespace detail {
inline std::string percent(double share) {
    char s[32];
    std::snprintf(s, sizeof s, "%.1f", 100 * share);
    return s;
}
}  // namespace detail

inline std::string markdown_evaluation(const std::string& title, const Evaluation& e) {
    using detail::percent;
    std::ostringstream os;
    os.setf(std::ios::fixed);
    const Metrics& m = e.metrics;
    os << "### " << title << "\n\n| targets | <5% | <10% | <15% | Abs Rel | Sq Rel | RMSE | RMSE log |\n"
       << "|---|---|---|---|---|---|---|---|\n";
    os.precision(2);
    os << "| " << m.count << " | " << percent(m.lt5) << " | " << percent(m.lt10) << " | " << percent(m.lt15) << " | "
       << percent(m.abs_rel) << " | " << m.sq_rel << " | " << m.rmse << " | ";
    os.precision(3);
    // With intervals, each bin's coverage too: an interval must hold at every range, not on average.
    const bool per_bin = e.intervals && e.intervals_by_distance.size() == e.by_distance.size();
    os << m.rmse_log << " |\n\nBy true distance:\n\n| metres | targets | <10% | Abs Rel |"
       << (per_bin ? " 80 % covers | 90 % covers | 90 % width (m) |\n|---|---|---|---|---|---|---|\n" : "\n|---|---|---|---|\n");
    for (std::size_t i = 0; i < e.by_distance.size(); ++i) {
        const DistanceBin& b = e.by_distance[i];
        os << "| " << nlohmann::json(b.lo).dump()
           << (std::isinf(b.hi) ? std::string("+") : "-" + nlohmann::json(b.hi).dump()) << " | ";
        if (b.metrics) os << b.metrics->count << " | " << percent(b.metrics->lt10) << " | " << percent(b.metrics->abs_rel) << " |";
        else os << "0 | | |";
        if (per_bin) {
            if (const auto& iv = e.intervals_by_distance[i])
                os << " " << percent(iv->coverage80) << " | " << percent(iv->coverage90) << " | " << std::setprecision(1)
                   << iv->metres90 << " |" << std::setprecision(2);
            else
                os << " | | |";
        }
        os << "\n";
    }
    if (e.intervals) {
        const IntervalMetrics& iv = *e.intervals;
        os << "\nIntervals (uncertainty head): 80 % interval covers " << percent(iv.coverage80)
           << " % of the targets (mean width " << percent(iv.width80) << " % of the distance), 90 % covers "
           << percent(iv.coverage90) << " % (width " << percent(iv.width90) << " %)\n";
    }
    os << "\n(shares and Abs Rel in %)\n";
    return os.str();
}

}  // namespace r4d::eval
