#include <doctest/doctest.h>

#include <r4d/baselines/svr.hpp>
#include <r4d/eval/evaluate.hpp>

#include <limits>

#include "synthetic.hpp"

using namespace r4d;

TEST_CASE("SVR learns the pinhole law d = f H / h from boxes") {
    const auto train = test::pinhole_frames(200, 1);
    const auto val = test::pinhole_frames(60, 2);
    for (auto features : {baselines::SvrFeatures::inverse, baselines::SvrFeatures::pixels}) {
        CAPTURE(static_cast<int>(features));
        baselines::SVR svr({.features = features});
        svr.fit(train);
        CHECK(svr.support_vectors() > 0);
        const auto e = eval::evaluate(svr, val);
        MESSAGE("SVR on the pinhole world: abs_rel " << e.metrics.abs_rel << ", <5% " << e.metrics.lt5);
        CHECK(e.metrics.count == 180);
        CHECK(e.metrics.abs_rel < 0.02);
        CHECK(e.metrics.lt5 > 0.95);
    }
}

TEST_CASE("SVR: subsampling, determinism, moves") {
    const auto train = test::pinhole_frames(100, 3);
    const auto val = test::pinhole_frames(20, 4);
    baselines::SVR a({.max_samples = 120}), b({.max_samples = 120});
    a.fit(train);
    b.fit(train);
    CHECK(a.support_vectors() <= 120);
    const auto pa = eval::evaluate(a, val).predictions;
    CHECK(pa == eval::evaluate(b, val).predictions);
    baselines::SVR moved = std::move(a);  // the model's pointers into its training nodes survive
    CHECK(eval::evaluate(moved, val).predictions == pa);
}

TEST_CASE("SVR errors") {
    auto frames = test::pinhole_frames(5, 5);
    baselines::SVR svr;
    SUBCASE("not fitted") {
        const Frame* p = &frames[0];
        CHECK_THROWS_WITH_AS(svr.predict(std::span<const Frame* const>(&p, 1)), doctest::Contains("not been fitted"),
                             r4d::Error);
    }
    SUBCASE("no targets") {
        for (auto& f : frames) f.targets.clear();
        CHECK_THROWS_WITH_AS(svr.fit(frames), doctest::Contains("no training target"), r4d::Error);
    }
    SUBCASE("no ground truth") {
        frames[2].targets[1].distance.reset();
        CHECK_THROWS_WITH_AS(svr.fit(frames), doctest::Contains("target 1 of frame '2'"), r4d::Error);
    }
    SUBCASE("non-finite ground truth") {
        frames[1].targets[0].distance = std::numeric_limits<double>::infinity();
        CHECK_THROWS_WITH_AS(svr.fit(frames), doctest::Contains("finite"), r4d::Error);
    }
    SUBCASE("zero-area box") {
        frames[0].targets[0].box = Box2D(5, 5, 5, 20);
        CHECK_THROWS_WITH_AS(svr.fit(frames), doctest::Contains("zero area"), r4d::Error);
    }
    SUBCASE("bad options") {
        CHECK_THROWS_AS(baselines::SVR({.C = -1}), r4d::Error);
        CHECK_THROWS_AS(baselines::SVR({.gamma = std::numeric_limits<double>::quiet_NaN()}), r4d::Error);
    }
}
