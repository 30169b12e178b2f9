// The paper's seven metrics against numbers worked out by hand, the distance breakdown, JSON,
// and the error cases.
#include <doctest/doctest.h>

#include <r4d/eval/metrics.hpp>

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
    eval::write_metrics_json(dir / "results.json", m, bins);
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
    CHECK_FALSE(eval::metrics_json(m).contains("by_distance"));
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
