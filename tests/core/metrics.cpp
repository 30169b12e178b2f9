// The paper's seven metrics against numbers worked out by hand, the distance breakdown, JSON,
// and the error cases.
#include <doctest/doctest.h>

#include <r4d/eval/metrics.hpp>
#include <r4d/eval/table.hpp>

#include <cmath>
#include <fstream>
#include <limits>
#include <vector>

#include "core/temp_dir.hpp"

using namespace r4d;
using doctest::Approx;

namespace {

// Relative errors 0.03, 0.08, 0.12, 0.30 (ground truth 100) and 0.06 (ground truth 50).
const std::vector<double> predictions{103, 108, 88, 130, 47};
const std::vector<double> truths{100, 100, 100, 100, 50};

}  // namespace

TEST_CASE("the seven metrics on hand-computed numbers") {
    const eval::Metrics m = eval::compute_metrics(predictions, truths);
    CHECK(m.count == 5);
    CHECK(m.lt5 == Approx(1.0 / 5));   // 0.03
    CHECK(m.lt10 == Approx(3.0 / 5));  // 0.03, 0.08, 0.06
    CHECK(m.lt15 == Approx(4.0 / 5));  // and 0.12
    CHECK(m.abs_rel == Approx(0.59 / 5));
    // (9 + 64 + 144 + 900) / 100 + 9 / 50 = 11.35
    CHECK(m.sq_rel == Approx(11.35 / 5));
    // (9 + 64 + 144 + 900 + 9) / 5 = 225.2
    CHECK(m.rmse == Approx(std::sqrt(225.2)));
    CHECK(m.rmse == Approx(15.0066652));
    // ln 1.03, ln 1.08, ln 0.88, ln 1.3, ln 0.94
    CHECK(m.rmse_log == Approx(0.1384209));

    // A perfect prediction.
    const eval::Metrics exact = eval::compute_metrics(std::vector<double>{12.5}, std::vector<double>{12.5});
    CHECK(exact.lt5 == 1.0);
    CHECK(exact.abs_rel == 0.0);
    CHECK(exact.rmse == 0.0);
    CHECK(exact.rmse_log == 0.0);

    // The thresholds are strict: 1 m off at 20 m is exactly 5 % (1/20 rounds to the same double as
    // 0.05), so it is not below 5 %.
    const eval::Metrics edge = eval::compute_metrics(std::vector<double>{21.0, 19.5}, std::vector<double>{20.0, 20.0});
    CHECK(edge.lt5 == 0.5);  // only the 2.5 % error
    CHECK(edge.lt10 == 1.0);

    // Accumulating pair by pair gives the same result.
    eval::MetricsAccumulator acc;
    for (std::size_t i = 0; i < predictions.size(); ++i) acc.add(predictions[i], truths[i]);
    CHECK(acc.result().rmse_log == m.rmse_log);
}

TEST_CASE("breakdown by ground-truth distance") {
    const std::vector<double> edges{0, 60, std::numeric_limits<double>::infinity()};
    const auto bins = eval::metrics_by_distance(predictions, truths, edges);
    REQUIRE(bins.size() == 2);
    CHECK(bins[0].lo == 0);
    CHECK(bins[0].hi == 60);
    REQUIRE(bins[0].metrics.has_value());
    CHECK(bins[0].metrics->count == 1);
    CHECK(bins[0].metrics->abs_rel == Approx(0.06));
    CHECK(bins[0].metrics->rmse == Approx(3.0));
    CHECK(bins[0].metrics->lt10 == 1.0);
    REQUIRE(bins[1].metrics.has_value());
    CHECK(bins[1].metrics->count == 4);
    CHECK(bins[1].metrics->lt10 == Approx(0.5));
    CHECK(bins[1].metrics->rmse == Approx(std::sqrt(1117.0 / 4)));

    // Bins are [lo, hi); an empty bin has no metrics; pairs beyond the edges fall in none.
    const std::vector<double> tight{50, 100, 150};
    const auto t = eval::metrics_by_distance(predictions, truths, tight);
    CHECK(t[0].metrics->count == 1);
    CHECK(t[1].metrics->count == 4);
    const std::vector<double> gap{0, 10, 20};
    const auto g = eval::metrics_by_distance(predictions, truths, gap);
    CHECK_FALSE(g[0].metrics.has_value());
    CHECK_FALSE(g[1].metrics.has_value());

    CHECK(eval::metrics_by_distance(predictions, truths).size() == eval::default_bin_edges().size() - 1);
}

TEST_CASE("metrics as results.json") {
    const eval::Metrics m = eval::compute_metrics(predictions, truths);
    const auto bins = eval::metrics_by_distance(predictions, truths);
    r4d::test::TempDir dir;
    eval::Evaluation e;
    e.metrics = m;
    e.by_distance = bins;
    { std::ofstream(dir / "results.json") << nlohmann::json(e).dump(2); }
    std::ifstream in(dir / "results.json");
    const nlohmann::json j = nlohmann::json::parse(in);
    for (const char* key : {"lt5", "lt10", "lt15", "abs_rel", "sq_rel", "rmse", "rmse_log", "count"})
        CHECK_MESSAGE(j.contains(key), key);
    CHECK(j["lt10"].get<double>() == m.lt10);
    CHECK(j["rmse_log"].get<double>() == m.rmse_log);
    CHECK(j["count"].get<int>() == 5);
    REQUIRE(j["by_distance"].size() == bins.size());
    CHECK(j["by_distance"][0]["lo"] == 0.0);
    CHECK(j["by_distance"][0]["count"] == 0);           // [0, 40) is empty here
    CHECK(j["by_distance"].back()["hi"].is_null());     // infinity
    CHECK(j["by_distance"].back()["count"] == 4);
    CHECK_FALSE(nlohmann::json(m).contains("by_distance"));
}

// The one metrics schema (docs/data.md, "Metrics files"): written, read back, the same values.
TEST_CASE("metrics schema: to_json then from_json gives the same values") {
    const eval::Metrics m = eval::compute_metrics(predictions, truths);
    const auto same_metrics = [](const eval::Metrics& a, const eval::Metrics& b) {
        CHECK(a.count == b.count);
        CHECK(a.lt5 == b.lt5);
        CHECK(a.lt10 == b.lt10);
        CHECK(a.lt15 == b.lt15);
        CHECK(a.abs_rel == b.abs_rel);
        CHECK(a.sq_rel == b.sq_rel);
        CHECK(a.rmse == b.rmse);
        CHECK(a.rmse_log == b.rmse_log);
    };
    // Through text, as a file holds it, and with ordered_json (the commands' keys in written order).
    same_metrics(nlohmann::json::parse(nlohmann::json(m).dump()).get<eval::Metrics>(), m);
    same_metrics(nlohmann::ordered_json(m).get<eval::Metrics>(), m);

    eval::Evaluation e;
    e.metrics = m;
    e.by_distance = eval::metrics_by_distance(predictions, truths);
    e.seconds_per_target = 0.00125;
    const std::vector<Spread> spreads{{2, 2}, {3, 4}, {4, 4}, {5, 5}, {1, 2}};
    e.intervals = eval::interval_metrics(predictions, truths, spreads);
    e.intervals_by_distance.assign(e.by_distance.size(), std::nullopt);
    e.intervals_by_distance.back() = e.intervals;
    const eval::MethodRow row{"R4D", e, 12.5};
    const nlohmann::json j = nlohmann::json::parse(nlohmann::json(row).dump());
    for (const char* key : {"name", "count", "lt5", "lt10", "lt15", "abs_rel", "sq_rel", "rmse", "rmse_log",
                            "by_distance", "intervals", "intervals_by_distance", "seconds_per_target", "train_seconds"})
        CHECK_MESSAGE(j.contains(key), key);
    CHECK(j.size() == 14);
    const auto back = j.get<eval::MethodRow>();
    CHECK(back.name == "R4D");
    CHECK(back.train_seconds == 12.5);
    CHECK(back.evaluation.seconds_per_target == 0.00125);
    same_metrics(back.evaluation.metrics, m);
    REQUIRE(back.evaluation.by_distance.size() == e.by_distance.size());
    for (std::size_t b = 0; b < e.by_distance.size(); ++b) {
        CAPTURE(b);
        CHECK(back.evaluation.by_distance[b].lo == e.by_distance[b].lo);
        CHECK(back.evaluation.by_distance[b].hi == e.by_distance[b].hi);  // infinity as null and back
        REQUIRE(back.evaluation.by_distance[b].metrics.has_value() == e.by_distance[b].metrics.has_value());
        if (e.by_distance[b].metrics) same_metrics(*back.evaluation.by_distance[b].metrics, *e.by_distance[b].metrics);
    }
    REQUIRE(back.evaluation.intervals);
    const eval::IntervalMetrics &a = *back.evaluation.intervals, &b = *e.intervals;
    CHECK(a.count == b.count);
    CHECK(a.coverage80 == b.coverage80);
    CHECK(a.coverage90 == b.coverage90);
    CHECK(a.width80 == b.width80);
    CHECK(a.width90 == b.width90);
    CHECK(a.metres90 == b.metres90);
    CHECK(a.score90 == b.score90);
    REQUIRE(back.evaluation.intervals_by_distance.size() == e.by_distance.size());
    CHECK_FALSE(back.evaluation.intervals_by_distance.front());
    REQUIRE(back.evaluation.intervals_by_distance.back());
    CHECK(back.evaluation.intervals_by_distance.back()->score90 == b.score90);
    REQUIRE(a.curve.size() == b.curve.size());
    for (std::size_t k = 0; k < a.curve.size(); ++k)
        CHECK((a.curve[k].expected == b.curve[k].expected && a.curve[k].observed == b.curve[k].observed));
    // Without training time or intervals, the row has neither key.
    const nlohmann::json bare = eval::MethodRow{"Zhu", eval::Evaluation{m, {}, {}, {}, {}, {}, 0.5, {}}, std::nullopt};
    CHECK_FALSE(bare.contains("train_seconds"));
    CHECK_FALSE(bare.contains("intervals"));
    CHECK_FALSE(bare.get<eval::MethodRow>().train_seconds);
}

TEST_CASE("metrics schema: a missing key or a bad value is an error that names the key") {
    const nlohmann::json good = eval::compute_metrics(predictions, truths);
    for (const char* key : {"count", "lt5", "lt10", "lt15", "abs_rel", "sq_rel", "rmse", "rmse_log"}) {
        CAPTURE(key);
        nlohmann::json j = good;
        j.erase(key);
        CHECK_THROWS_WITH_AS(j.get<eval::Metrics>(), doctest::Contains((std::string("no key '") + key + "'").c_str()),
                             r4d::Error);
        j[key] = "0.5";
        CHECK_THROWS_WITH_AS(j.get<eval::Metrics>(), doctest::Contains((std::string("key '") + key + "'").c_str()), r4d::Error);
    }
    nlohmann::json j = good;
    j["count"] = 2.5;
    CHECK_THROWS_WITH_AS(j.get<eval::Metrics>(), doctest::Contains("key 'count' must be a count"), r4d::Error);
    j["count"] = -1;
    CHECK_THROWS_WITH_AS(j.get<eval::Metrics>(), doctest::Contains("key 'count' must be a count"), r4d::Error);
    // The old spellings are not read as the new.
    j = good;
    j.erase("count");
    j["targets"] = 5;
    CHECK_THROWS_WITH_AS(j.get<eval::Metrics>(), doctest::Contains("no key 'count'"), r4d::Error);
    CHECK_THROWS_WITH_AS(nlohmann::json::array().get<eval::Metrics>(), doctest::Contains("expected a JSON object"),
                         r4d::Error);

    nlohmann::json row = eval::MethodRow{"R4D", eval::Evaluation{eval::compute_metrics(predictions, truths), {}, {}, {}, {}, {}, 0.5, {}}, 3.0};
    CHECK_NOTHROW(row.get<eval::MethodRow>());
    for (const char* key : {"name", "by_distance", "seconds_per_target"}) {
        CAPTURE(key);
        nlohmann::json r = row;
        r.erase(key);
        CHECK_THROWS_WITH_AS(r.get<eval::MethodRow>(), doctest::Contains((std::string("no key '") + key + "'").c_str()),
                             r4d::Error);
    }
    row["latency_ms_per_target"] = 0.5;  // extra keys (a command's own fields) are allowed
    CHECK_NOTHROW(row.get<eval::MethodRow>());
    row["by_distance"] = nlohmann::json::array({{{"lo", 0}, {"count", 0}}});
    CHECK_THROWS_WITH_AS(row.get<eval::MethodRow>(), doctest::Contains("no key 'hi'"), r4d::Error);
    row["by_distance"] = nlohmann::json::array({{{"lo", 0}, {"hi", nullptr}, {"count", 0}}});
    CHECK(std::isinf(row.get<eval::MethodRow>().evaluation.by_distance.at(0).hi));
    row["intervals"] = {{"count", 3}};
    CHECK_THROWS_WITH_AS(row.get<eval::MethodRow>(), doctest::Contains("no key 'coverage80'"), r4d::Error);
    row.erase("intervals");
    row["intervals_by_distance"] = nlohmann::json::array({nullptr, nullptr});  // the row has one bin
    CHECK_THROWS_WITH_AS(row.get<eval::MethodRow>(), doctest::Contains("one entry per distance bin"), r4d::Error);
}

TEST_CASE("bad input is an error, never a NaN") {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    const auto one = [](double p, double g) {
        return eval::compute_metrics(std::vector<double>{10, p}, std::vector<double>{10, g});
    };
    CHECK_THROWS_WITH_AS(one(0.0, 10), doctest::Contains("prediction must be a positive finite distance, got 0 (pair 1)"),
                         r4d::Error);
    CHECK_THROWS_WITH_AS(one(-3.0, 10), doctest::Contains("prediction must be a positive finite distance, got -3"),
                         r4d::Error);
    CHECK_THROWS_WITH_AS(one(nan, 10), doctest::Contains("prediction must be a positive finite"), r4d::Error);
    CHECK_THROWS_WITH_AS(one(inf, 10), doctest::Contains("prediction must be a positive finite"), r4d::Error);
    CHECK_THROWS_WITH_AS(one(10, 0.0), doctest::Contains("ground truth must be a positive finite"), r4d::Error);
    CHECK_THROWS_WITH_AS(one(10, inf), doctest::Contains("ground truth must be a positive finite"), r4d::Error);
    CHECK_THROWS_WITH_AS(one(10, nan), doctest::Contains("ground truth must be a positive finite"), r4d::Error);
    CHECK_THROWS_WITH_AS(eval::compute_metrics({}, {}), doctest::Contains("no (prediction, ground truth) pairs"),
                         r4d::Error);
    CHECK_THROWS_WITH_AS(eval::compute_metrics(std::vector<double>{1, 2}, std::vector<double>{1}),
                         doctest::Contains("2 predictions for 1 ground truths"), r4d::Error);
    CHECK_THROWS_WITH_AS(eval::metrics_by_distance({}, {}), doctest::Contains("no (prediction, ground truth) pairs"),
                         r4d::Error);
    const std::vector<double> unordered{0, 50, 40};
    CHECK_THROWS_WITH_AS(eval::metrics_by_distance(predictions, truths, unordered),
                         doctest::Contains("bin edges must increase, got 50 then 40"), r4d::Error);
    const std::vector<double> single{0};
    CHECK_THROWS_WITH_AS(eval::metrics_by_distance(predictions, truths, single),
                         doctest::Contains("need at least two bin edges"), r4d::Error);
    // A bad pair outside every bin is still an error.
    const std::vector<double> narrow{0, 10};
    CHECK_THROWS_AS(eval::metrics_by_distance(std::vector<double>{-1.0}, std::vector<double>{100.0}, narrow),
                    r4d::Error);
}
