#include <doctest/doctest.h>

#include <r4d/baselines/disnet.hpp>
#include <r4d/eval/evaluate.hpp>

#include <filesystem>
#include <limits>

#include "synthetic.hpp"

using namespace r4d;

namespace {
baselines::DisNetOptions short_training() { return {.epochs = 60, .batch = 32, .lr = 3e-3}; }
}  // namespace

TEST_CASE("DisNet learns the pinhole law; training is deterministic; weights round-trip") {
    const auto train = test::pinhole_frames(200, 11);
    const auto val = test::pinhole_frames(60, 12);
    baselines::DisNet a(short_training()), b(short_training());
    const double loss = a.fit(train);
    CHECK(loss == b.fit(train));
    const auto e = eval::evaluate(a, val);
    MESSAGE("DisNet on the pinhole world: abs_rel " << e.metrics.abs_rel << ", <10% " << e.metrics.lt10);
    CHECK(e.metrics.abs_rel < 0.03);
    CHECK(e.metrics.lt10 > 0.95);
    CHECK(eval::evaluate(b, val).predictions == e.predictions);

    const auto path = std::filesystem::temp_directory_path() / "r4d_test_baselines_disnet.safetensors";
    a.save(path);
    baselines::DisNet c(short_training());
    CHECK(eval::evaluate(c, val).predictions != e.predictions);
    c.load(path);  // the scaler buffers come back with the weights
    CHECK(eval::evaluate(c, val).predictions == e.predictions);
    std::filesystem::remove(path);

    baselines::DisNet other({.epochs = 60, .batch = 32, .lr = 3e-3, .seed = 2});
    other.fit(train);
    CHECK(eval::evaluate(other, val).predictions != e.predictions);
}

TEST_CASE("DisNet reads the class's size prior") {
    // Same boxes, a class twice as tall: a distance law that only the prior can explain.
    auto train = test::pinhole_frames(200, 13);
    for (std::size_t i = 0; i < train.size(); i += 2)
        for (auto& t : train[i].targets) t.type = "Truck", *t.distance *= 2.0;
    baselines::DisNet net({.epochs = 60, .batch = 32, .lr = 3e-3,
                           .priors = {{"Car", {1.5, 1.6, 3.9}}, {"Truck", {3.0, 2.5, 10.0}}}});
    net.fit(train);
    Frame f = test::pinhole_frames(1, 14, 1).front();
    const double car = *f.targets[0].distance;
    const Frame* p = &f;
    const double as_car = net.predict(std::span<const Frame* const>(&p, 1))[0][0].distance;
    f.targets[0].type = "Truck";
    const double as_truck = net.predict(std::span<const Frame* const>(&p, 1))[0][0].distance;
    CHECK(as_car == doctest::Approx(car).epsilon(0.1));
    CHECK(as_truck == doctest::Approx(2 * car).epsilon(0.1));
}

TEST_CASE("DisNet errors and edge cases") {
    auto frames = test::pinhole_frames(4, 15);
    baselines::DisNet net({.epochs = 1});
    SUBCASE("no targets") {
        for (auto& f : frames) f.targets.clear();
        CHECK_THROWS_WITH_AS(net.fit(frames), doctest::Contains("no training target"), r4d::Error);
    }
    SUBCASE("non-finite ground truth") {
        frames[3].targets[2].distance = std::numeric_limits<double>::quiet_NaN();
        CHECK_THROWS_WITH_AS(net.fit(frames), doctest::Contains("target 2 of frame '3'"), r4d::Error);
    }
    SUBCASE("a class without a size prior") {
        frames[1].targets[0].type = "Pedestrian";
        CHECK_THROWS_WITH_AS(net.fit(frames), doctest::Contains("no size prior for class 'Pedestrian'"), r4d::Error);
    }
    SUBCASE("no image size") {
        frames[0].width = 0;
        CHECK_THROWS_WITH_AS(net.fit(frames), doctest::Contains("image size"), r4d::Error);
    }
    SUBCASE("frames without targets give empty predictions") {
        net.fit(frames);
        Frame empty = frames[0];
        empty.targets.clear();
        const Frame* p[2] = {&empty, &frames[1]};
        const auto out = net.predict(std::span<const Frame* const>(p, 2));
        REQUIRE(out.size() == 2);
        CHECK(out[0].empty());
        CHECK(out[1].size() == 3);
    }
    SUBCASE("bad options") {
        CHECK_THROWS_AS(baselines::DisNet({.epochs = 0}), r4d::Error);
        CHECK_THROWS_AS(baselines::DisNet({.priors = {{"Car", {0, 1, 1}}}}), r4d::Error);
    }
    SUBCASE("a weight file of something else") {
        const auto path = std::filesystem::temp_directory_path() / "r4d_test_baselines_other.safetensors";
        Rng rng(1);
        nn::Linear linear(2, 2, rng);
        io::save_weights(linear, path);
        CHECK_THROWS_WITH_AS(net.load(path), doctest::Contains("not a DisNet"), r4d::Error);
        std::filesystem::remove(path);
    }
}
