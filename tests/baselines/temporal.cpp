// The track baselines: the size-ratio rule from a track's own LiDAR past, and a single-frame
// estimate smoothed along the track by a Kalman filter, on hand-made tracks.
#include <doctest/doctest.h>

#include <r4d/baselines/temporal.hpp>
#include <r4d/core/random.hpp>

#include <cmath>
#include <span>
#include <string>
#include <vector>

using namespace r4d;

namespace {

// A stand-in single-frame model: the true distance times (1 + noise), seeded per call order.
struct Noisy {
    double sigma = 0.1;
    Rng rng{3};
    double fit(std::span<const Frame>) { return 0; }
    std::vector<std::vector<baselines::Prediction>> predict(std::span<const Frame* const> frames) {
        std::vector<std::vector<baselines::Prediction>> out;
        for (const Frame* f : frames) {
            out.emplace_back();
            for (const Target& t : f->targets) out.back().push_back({*t.distance * (1 + sigma * rng.normal())});
        }
        return out;
    }
};

// One track pulling away at 5 m/s from 40 m, 10 frames a second; box height 600 / distance.
std::vector<Frame> track(const std::string& sequence, int frames, bool with_past) {
    std::vector<Frame> out;
    for (int i = 0; i < frames; ++i) {
        Frame f;
        f.id = sequence + "/" + std::to_string(i);
        f.camera = Camera::pinhole(400, 400, 320, 96);
        f.width = 640, f.height = 192;
        const double d = 40 + 0.5 * i, h = 600 / d;
        f.targets.push_back({Box2D(300, 100 - h, 300 + 1.2 * h, 100), "Car", d, 3});
        if (with_past) {
            const double then = 30, hp = 600 / then;
            f.references.push_back({Box2D(300, 100 - hp, 300 + 1.2 * hp, 100), then, ReferenceKind::lidar, 1, "Car",
                                    PastObservation{3, 0.1 * i + 2, 0, true, 0}});
        }
        out.push_back(std::move(f));
    }
    return out;
}

std::vector<const Frame*> pointers(const std::vector<Frame>& frames) {
    std::vector<const Frame*> p;
    for (const Frame& f : frames) p.push_back(&f);
    return p;
}

}  // namespace

TEST_CASE("the size-ratio rule carries a track's measured distance; without one the fallback answers") {
    baselines::SizeRatioRule<Noisy> rule(Noisy{0.2});
    const auto frames = track("0001", 20, true);
    const auto p = rule.predict(pointers(frames));
    for (std::size_t i = 0; i < frames.size(); ++i)
        CHECK(p[i][0].distance == doctest::Approx(*frames[i].targets[0].distance).epsilon(1e-9));
    auto other = track("0002", 5, true);
    other[2].targets[0].track = 4;  // another track's past is not its own: the fallback answers
    const auto q = rule.predict(pointers(other));
    CHECK(q[1][0].distance == doctest::Approx(*other[1].targets[0].distance).epsilon(1e-9));
    CHECK(std::abs(q[2][0].distance - *other[2].targets[0].distance) > 1e-6);
}

TEST_CASE("the Kalman filter smooths a noisy single-frame estimate along each track, causally") {
    baselines::KalmanSmoothed<Noisy> kalman(Noisy{0.1}, {.rate = 10});
    const auto train = track("0000", 200, false);
    kalman.fit(train);
    CHECK(kalman.relative_sigma() == doctest::Approx(0.1).epsilon(0.25));
    const auto frames = track("0001", 100, false);
    const auto smoothed = kalman.predict(pointers(frames));
    Noisy raw{0.1};
    const auto single = raw.predict(pointers(frames));
    double smoothed_error = 0, single_error = 0;
    for (std::size_t i = 20; i < frames.size(); ++i) {  // after the filter has settled
        const double d = *frames[i].targets[0].distance;
        smoothed_error += std::abs(smoothed[i][0].distance / d - 1);
        single_error += std::abs(single[i][0].distance / d - 1);
    }
    CHECK(smoothed_error < 0.5 * single_error);
    // Causal: a frame's estimate does not change with the frames after it.
    baselines::KalmanSmoothed<Noisy> again(Noisy{0.1}, {.rate = 10});
    again.fit(train);
    const auto all = pointers(frames);
    const auto first = again.predict(std::span<const Frame* const>(all).subspan(0, 10));
    for (std::size_t i = 0; i < 10; ++i) CHECK(first[i][0].distance == smoothed[i][0].distance);
    Frame bad = frames[0];
    bad.id = "no-slash";
    const Frame* b = &bad;
    CHECK_THROWS_WITH_AS(again.predict(std::span<const Frame* const>(&b, 1)), doctest::Contains("is not '<sequence>/<frame>'"),
                         r4d::Error);
}
