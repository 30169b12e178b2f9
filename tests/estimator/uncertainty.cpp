// The uncertainty head (LaplaceHead), the interval metrics and their calibration, and the parity
// sample every weight file carries.
#include <doctest/doctest.h>

#include <r4d/estimator.hpp>
#include <r4d/eval/evaluate.hpp>
#include <r4d/train/trainer.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <numeric>
#include <random>
#include <span>

#include "estimator_checks.hpp"
#include "toy.hpp"

using namespace r4d;

namespace {

using GeoLaplace = Estimator<backbone::None, nodes<BoxEmbedding<16>>, edges<SharedReference, GeoRatio<16>>,
                             fusion::Attention<2, 16>, heads<BasicLaplaceHead<32>, BasicRelativeHead<32>>>;
using GeoPoint = Estimator<backbone::None, nodes<BoxEmbedding<16>>, edges<SharedReference, GeoRatio<16>>,
                           fusion::Attention<2, 16>, heads<BasicAbsoluteHead<32>, BasicRelativeHead<32>>>;

using test::pointers;

std::filesystem::path temp_file(const std::string& name) {
    const auto dir = std::filesystem::temp_directory_path() / "r4d_test_uncertainty";
    std::filesystem::create_directories(dir);
    return dir / name;
}

train::TrainerOptions toy_recipe() {
    train::TrainerOptions opt{.epochs = 16, .batch_frames = 8, .lr = 3e-3, .warmup_iters = 20};
    opt.reference_dropout = 0.5;
    opt.progress = train::TrainerOptions::Progress::never;
    return opt;
}

// A Laplace-head estimator trained on the toy world (once per test run).
GeoLaplace& trained() {
    static GeoLaplace est = [] {
        GeoLaplace e({.seed = 3});
        train::Trainer<GeoLaplace>(toy_recipe()).fit(e, test::toy_frames(200, 61));
        return e;
    }();
    return est;
}

}  // namespace

TEST_CASE("LaplaceHead passes the gradient check end to end (distance, spread, through the estimator)") {
    auto frames = test::toy_frames(3, 11);
    frames[0].references.clear();
    const std::vector<double> offsets{30.0, -20.0, 5.0, 0.0, 12.0, -7.0};
    GeoLaplace est;
    const auto names = nn::parameter_names(est);
    CHECK(std::find(names.begin(), names.end(), "heads.laplace.calibration") != names.end());
    CHECK(std::find(names.begin(), names.end(), "heads.laplace.spread.layers.2.linear.bias") != names.end());
    // The spread's likelihood holds the distance and the head input fixed (a stop-gradient), so
    // it is checked on its own: with only its weight on, against the spread MLP's parameters
    // (the others frozen); with its weight off, everything else.
    const auto check = [&](const LossWeights& w, bool spread_only) {
        est.visit_parameters([&](const std::string& n, nn::Parameter& p) {
            if (n != "heads.laplace.calibration") p.frozen = spread_only != n.starts_with("heads.laplace.spread.");
        });
        test::check_estimator_gradients(est, frames, offsets, w);
    };
    SUBCASE("the spread's likelihood") { check({.absolute = 0, .relative = 0, .spread = 1}, true); }
    SUBCASE("the distance and the relative head") { check({.absolute = 1, .relative = 1, .spread = 0}, false); }
}

TEST_CASE("LaplaceHead's spread cannot move the distance: it trains as AbsoluteHead's") {
    // Same seed, same data: the distance MLP and everything below it get the same gradients
    // as with AbsoluteHead (the spread's gradient stops at the head input), so one step moves
    // the shared parameters identically.
    const auto frames = test::toy_frames(4, 12);
    const auto batch = pointers(frames);
    GeoLaplace a;
    GeoPoint b;
    // Give both the same weights where they share names (mlp.*, nodes, edges, fusion, relative).
    std::map<std::string, Matrix> shared;
    a.visit_parameters([&](const std::string& n, nn::Parameter& p) {
        std::string key = n;
        if (key.starts_with("heads.laplace.mlp.")) key.replace(0, 13, "heads.absolute");
        shared[key] = p.value;
    });
    b.visit_parameters([&](const std::string& n, nn::Parameter& p) {
        REQUIRE(shared.count(n));
        p.value = shared[n];
    });
    nn::zero_grad(a);
    nn::zero_grad(b);
    const auto la = a.train_step(batch), lb = b.train_step(batch);
    CHECK(la.of("laplace") != lb.of("absolute"));  // the likelihood is in it
    std::map<std::string, Matrix> grads;
    a.visit_parameters([&](const std::string& n, nn::Parameter& p) {
        if (!n.starts_with("heads.laplace.spread") && !n.starts_with("heads.laplace.calibration"))
            grads[n.starts_with("heads.laplace.mlp.") ? "heads.absolute" + n.substr(13) : n] = p.grad;
    });
    b.visit_parameters([&](const std::string& n, nn::Parameter& p) {
        CAPTURE(n);
        CHECK((grads.at(n).array() == p.grad.array()).all());
    });
    CHECK(a.predict(frames[0])[0].distance == b.predict(frames[0])[0].distance);
    CHECK(a.predict(frames[0])[0].spread.known());
    CHECK_FALSE(b.predict(frames[0])[0].spread.known());
}

TEST_CASE("LaplaceHead learns wider intervals without references; calibrated 90 % intervals cover ~90 %") {
    GeoLaplace& est = trained();
    // The toy world: a target's box leaves its distance ambiguous, any reference fixes it.
    auto with = test::toy_frames(150, 62), without = test::toy_frames(150, 63);
    for (Frame& f : without) f.references.clear();
    const auto e_with = eval::evaluate(est, with), e_without = eval::evaluate(est, without);
    REQUIRE(e_with.intervals);
    REQUIRE(e_without.intervals);
    const auto mean = [](const std::vector<Spread>& v) {
        double sum = 0;
        for (const Spread& s : v) sum += s.mean();
        return sum / static_cast<double>(v.size());
    };
    MESSAGE("mean spread with references " << mean(e_with.spreads) << " m, without " << mean(e_without.spreads)
                                           << " m; raw 90 % coverage " << e_with.intervals->coverage90 << " / "
                                           << e_without.intervals->coverage90);
    CHECK(mean(e_without.spreads) > 2 * mean(e_with.spreads));
    CHECK(e_without.metrics.abs_rel > 2 * e_with.metrics.abs_rel);

    // Post-hoc calibration on held-out frames, checked on others.
    GeoLaplace copy = est;
    const auto calibration = test::toy_frames(150, 64), test_frames = test::toy_frames(300, 65);
    const SpreadCalibration c = eval::calibrate_spread(copy, std::span<const Frame>(calibration));
    CHECK(c.below.factor > 0);
    CHECK(c.above.factor > 0);
    CHECK(eval::calibrate_spread(copy, std::span<const Frame>(calibration)) == c);  // fitted on the raw spread again
    const auto after = eval::evaluate(copy, test_frames);
    MESSAGE("calibration " << eval::describe(c) << ": 90 % coverage " << after.intervals->coverage90 << ", 80 % "
                                  << after.intervals->coverage80 << ", width90 " << after.intervals->width90);
    CHECK(after.intervals->coverage90 >= 0.82);
    CHECK(after.intervals->coverage90 <= 0.97);
    CHECK(after.predictions == eval::evaluate(est, test_frames).predictions);  // the distance is untouched
    // The factor is a buffer of the weight file: a saved and loaded copy gives the same spreads.
    const auto path = temp_file("calibrated.safetensors");
    copy.save(path);
    GeoLaplace loaded;
    CHECK(loaded.load(path).sample_checked);
    CHECK(eval::evaluate(loaded, test_frames).spreads == after.spreads);
}

TEST_CASE("LaplaceHead training is deterministic") {
    GeoLaplace again({.seed = 3});
    train::Trainer<GeoLaplace>(toy_recipe()).fit(again, test::toy_frames(200, 61));
    const auto frames = test::toy_frames(20, 66);
    const auto a = eval::evaluate(trained(), frames), b = eval::evaluate(again, frames);
    CHECK(a.predictions == b.predictions);
    CHECK(a.spreads == b.spreads);
}

TEST_CASE("intervals in log distance, a scale on each side; their metrics, the interval score and the fixed-percentage baseline") {
    // Predictions 100 m everywhere; truths above them by 0, 1, ..., 9 % in log distance, spread
    // 1 m on both sides (0.01 in log distance). The 90 % interval is 100 exp(-/+0.02303), the
    // 80 % one 100 exp(-/+0.01609).
    std::vector<double> pred(10, 100.0), truth;
    std::vector<Spread> spread(10, Spread{1, 1, 1});
    for (int i = 0; i < 10; ++i) truth.push_back(100.0 * std::exp(0.01 * i));
    const Interval iv = spread_interval(100, {1, 1, 1}, 0.9);
    CHECK(iv.low == doctest::Approx(100 * std::exp(-0.01 * std::log(10.0))));
    CHECK(iv.high == doctest::Approx(100 * std::exp(0.01 * std::log(10.0))));
    CHECK(iv.high - 100 > 100 - iv.low);  // reaches further above
    const Interval lopsided = spread_interval(100, {1, 3, 1}, 0.9);
    CHECK(lopsided.low == doctest::Approx(iv.low));
    CHECK(lopsided.high == doctest::Approx(100 * std::exp(0.03 * std::log(10.0))));
    // Every tail gives ln 10 at 90 %; a lighter one puts the 80 % interval nearer the 90 % one.
    CHECK(half_width(0.9, 0.5) == doctest::Approx(std::log(10.0)));
    CHECK(half_width(0.8, 1.0) == doctest::Approx(std::log(5.0)));
    CHECK(half_width(0.8, 0.5) > half_width(0.8, 1.0));
    const auto m = eval::interval_metrics(pred, truth, spread);
    CHECK(m.count == 10);
    CHECK(m.coverage90 == doctest::Approx(0.3));  // errors 0, 1, 2 %
    CHECK(m.coverage80 == doctest::Approx(0.2));  // errors 0, 1 %
    CHECK(m.metres90 == doctest::Approx(iv.high - iv.low));
    double score = 0;  // each miss costs 20 x its distance from the interval, beyond the width
    for (double y : truth) score += iv.high - iv.low + 20 * std::max(0.0, y - iv.high);
    CHECK(m.score90 == doctest::Approx(score / 10));
    CHECK(eval::interval_score({90, 110}, 120, 0.9) == doctest::Approx(20 + 20 * 10));
    CHECK(eval::interval_score({90, 110}, 85, 0.8) == doctest::Approx(20 + 10 * 5));
    REQUIRE(m.curve.size() == 19);
    CHECK(m.curve[17].expected == doctest::Approx(0.9));
    CHECK(m.curve[17].observed == doctest::Approx(m.coverage90));
    for (std::size_t k = 1; k < m.curve.size(); ++k) CHECK(m.curve[k].observed >= m.curve[k - 1].observed);

    // Split-conformal, side by side: with 10 held-out targets the side's 95 % quantile is the
    // min(10, ceil(11 x 0.95))-th score, the largest: 9 % above. With one prediction for all,
    // every power and exponent gives the same intervals; the first (power 1, exponent 0) is kept.
    // No truth lies below: that side shrinks to nothing. The tail puts the 80 % interval at the
    // ceil(11 x 0.8) = 9th error, 8 %: (ln 5 / ln 10)^tail = 8 / 9.
    const SpreadCalibration c = eval::fit_spread_calibration(pred, truth, spread);
    CHECK(c.above.factor == doctest::Approx(9 / std::log(10.0)));
    CHECK(c.above.power == 1);
    CHECK(c.above.exponent == 0);
    CHECK(c.below.factor == doctest::Approx(1e-6));
    CHECK(c.tail == doctest::Approx(std::log(8.0 / 9) / std::log(std::log(5.0) / std::log(10.0))));
    std::vector<Spread> calibrated;
    for (const Spread& s : spread) calibrated.push_back(c.apply(100, s.mean()));
    const auto after = eval::interval_metrics(pred, truth, calibrated);
    CHECK(after.coverage90 == 1.0);
    CHECK(after.coverage80 == doctest::Approx(0.9));
    const eval::FixedPercentage base = eval::fit_fixed_percentage(pred, truth);
    CHECK(base.half90 == doctest::Approx(std::exp(0.09) - 1));
    CHECK(base.half80 == doctest::Approx(std::exp(0.08) - 1));  // the ceil(11 x 0.8) = 9th
    const auto b = eval::interval_metrics(pred, truth, base);
    CHECK(b.coverage90 == 1.0);
    CHECK(b.coverage80 == doctest::Approx(0.9));
    CHECK(b.curve.empty());
    CHECK(b.metres90 == doctest::Approx(200 * base.half90));

    // Bad input is an error, never a NaN.
    spread[3] = {1, 0, 1};
    CHECK_THROWS_WITH_AS(eval::interval_metrics(pred, truth, spread), doctest::Contains("target 3"), r4d::Error);
    CHECK_THROWS_WITH_AS(eval::fit_spread_calibration(pred, truth, spread), doctest::Contains("target 3"), r4d::Error);
    pred[2] = 0;
    CHECK_THROWS_WITH_AS(eval::fit_fixed_percentage(pred, truth), doctest::Contains("target 2"), r4d::Error);
    CHECK_THROWS_WITH_AS(spread_interval(100, {1, 1, 1}, 1.0), doctest::Contains("coverage must be in (0, 1)"), r4d::Error);
    CHECK_THROWS_WITH_AS(spread_interval(0, {1, 1, 1}, 0.9), doctest::Contains("distance must be positive"), r4d::Error);
    CHECK_THROWS_WITH_AS(spread_interval(100, {1, NAN, 1}, 0.9), doctest::Contains("positive on both sides"), r4d::Error);
    CHECK_THROWS_WITH_AS(base.interval(100, 0.5), doctest::Contains("80 % and 90 % only"), r4d::Error);
    TargetPrediction no_spread;
    CHECK_THROWS_WITH_AS(no_spread.interval(0.9), doctest::Contains("no uncertainty head"), r4d::Error);
    GeoLaplace est;
    SpreadCalibration bad;
    bad.above.factor = 0;
    CHECK_THROWS_WITH_AS(est.calibrate_spread(bad), doctest::Contains("must be positive"), r4d::Error);
    bad.above.factor = 1, bad.tail = INFINITY;
    CHECK_THROWS_WITH_AS(est.calibrate_spread(bad), doctest::Contains("not finite"), r4d::Error);
}

TEST_CASE("the calibration finds each side's growth with distance, the tail, and beats the fixed percentage") {
    // Held-out targets at 40-120 m whose log error is Laplace-like with scale 0.02 (d / 50 m)
    // below and 0.03 (d / 50 m)^1.5 above (far targets underestimated more), from a model whose
    // spread says 3 % everywhere: right near 50 m, too sure beyond, and symmetric.
    Rng rng(5);
    std::uniform_real_distribution<double> where(40, 120), u(0, 1);
    const auto draw = [&](std::size_t n, std::vector<double>& pred, std::vector<double>& truth, std::vector<Spread>& spread) {
        for (std::size_t i = 0; i < n; ++i) {
            const double d = where(rng), r = d / 50, e = -std::log(1 - u(rng));
            const double log_error = u(rng) < 0.5 ? -0.02 * r * e : 0.03 * std::pow(r, 1.5) * e;
            pred.push_back(d), truth.push_back(d * std::exp(log_error)), spread.push_back({0.03 * d, 0.03 * d, 1});
        }
    };
    std::vector<double> pred, truth, test_pred, test_truth;
    std::vector<Spread> spread, test_spread;
    draw(3000, pred, truth, spread);
    draw(6000, test_pred, test_truth, test_spread);
    const SpreadCalibration c = eval::fit_spread_calibration(pred, truth, spread);
    MESSAGE("calibration " << eval::describe(c));
    CHECK(c.below.exponent == doctest::Approx(1).epsilon(0.25));
    CHECK(c.above.exponent == doctest::Approx(1.5).epsilon(0.2));
    CHECK(c.tail == doctest::Approx(1).epsilon(0.15));  // Laplace tails
    const eval::FixedPercentage base = eval::fit_fixed_percentage(pred, truth);
    for (std::size_t i = 0; i < test_spread.size(); ++i) test_spread[i] = c.apply(test_pred[i], test_spread[i].mean());
    // Near and far: the calibrated intervals hold in both; the fixed percentage only on average.
    for (const auto& range : {std::pair{40.0, 60.0}, std::pair{100.0, 120.0}}) {
        const double lo = range.first, hi = range.second;  // not a structured binding: CAPTURE's lambda takes it
        std::vector<double> p, t;
        std::vector<Spread> s;
        for (std::size_t i = 0; i < test_pred.size(); ++i)
            if (test_pred[i] >= lo && test_pred[i] < hi)
                p.push_back(test_pred[i]), t.push_back(test_truth[i]), s.push_back(test_spread[i]);
        const auto ours = eval::interval_metrics(p, t, s), fixed = eval::interval_metrics(p, t, base);
        CAPTURE(lo);
        CHECK(ours.coverage90 == doctest::Approx(0.9).epsilon(0.04));
        CHECK(ours.coverage80 == doctest::Approx(0.8).epsilon(0.06));
        CHECK(ours.score90 < fixed.score90);
    }
}

TEST_CASE("weight files carry a parity sample: load re-runs it and refuses altered weights") {
    GeoLaplace& est = trained();
    const auto path = temp_file("sample.safetensors");
    est.save(path);
    const auto file = io::read_safetensors(path);
    REQUIRE(file.metadata.count(sample::metadata_key));
    {
        GeoLaplace fresh({.seed = 9});
        const auto report = fresh.load(path);
        CHECK(report.sample_checked);
        CHECK(report.note.empty());
        CHECK(report.sample_difference == 0);  // the same build: bit for bit
    }
    SUBCASE("one altered value is refused, naming the largest difference; the estimator keeps its weights") {
        auto bad = file;
        bad.tensors.at("heads.laplace.mlp.layers.2.linear.bias").values[0] += 0.05f;  // 5 m
        const auto bad_path = temp_file("altered.safetensors");
        io::write_safetensors(bad_path, bad);
        GeoLaplace victim({.seed = 9});
        const Frame f = test::toy_frames(1, 70)[0];
        const double before = victim.predict(f)[0].distance;
        CHECK_THROWS_WITH_AS(victim.load(bad_path), doctest::Contains("largest difference is"), r4d::Error);
        CHECK_THROWS_WITH_AS(victim.load(bad_path), doctest::Contains("the distance of target"), r4d::Error);
        CHECK(victim.predict(f)[0].distance == before);
        // The check can be turned off (very large models): the file then loads as it is.
        const auto report = victim.load(bad_path, GeoLaplace::SampleCheck::off);
        CHECK(!report.sample_checked);
        CHECK(!report.note.empty());
        CHECK(victim.predict(f)[0].distance != before);
    }
    SUBCASE("a file without a sample (older) loads, with a note") {
        auto old = file;
        old.metadata.erase(sample::metadata_key);
        const auto old_path = temp_file("old.safetensors");
        io::write_safetensors(old_path, old);
        GeoLaplace fresh;
        const auto report = fresh.load(old_path);
        CHECK(!report.sample_checked);
        CHECK(report.note.find("no parity sample") != std::string::npos);
    }
    SUBCASE("a malformed sample is a clear error") {
        auto broken = file;
        broken.metadata[sample::metadata_key] = "{\"version\": 1, \"frame\": 3}";
        const auto broken_path = temp_file("broken.safetensors");
        io::write_safetensors(broken_path, broken);
        GeoLaplace fresh;
        CHECK_THROWS_WITH_AS(fresh.load(broken_path), doctest::Contains("malformed parity sample"), r4d::Error);
    }
}
