#pragma once
// Frames whose targets' distance follows the pinhole law d = f * H / h exactly: what a
// box-only baseline must learn.
#include <r4d/core/frame.hpp>
#include <r4d/core/random.hpp>

#include <string>
#include <vector>

namespace r4d::test {

inline constexpr double synthetic_focal = 720.0, synthetic_object_height = 1.5;

inline std::vector<Frame> pinhole_frames(int count, std::uint64_t seed, int targets_per_frame = 3) {
    Rng rng(seed);
    std::vector<Frame> frames;
    for (int i = 0; i < count; ++i) {
        Frame f;
        f.id = std::to_string(i);
        f.width = 1242, f.height = 375;
        for (int t = 0; t < targets_per_frame; ++t) {
            const double d = rng.uniform(15.0, 90.0);
            const double h = synthetic_focal * synthetic_object_height / d;
            const double w = h * rng.uniform(1.0, 1.3);
            const double x = rng.uniform(0.0, 1242.0 - w), y = rng.uniform(150.0, 375.0 - h);
            f.targets.push_back(Target{Box2D(x, y, x + w, y + h), "Car", d});
        }
        frames.push_back(std::move(f));
    }
    return frames;
}

}  // namespace r4d::test
