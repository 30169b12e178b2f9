#pragma once
// Detector-like 2D box noise: each edge of a box moves by an independent normal offset whose
// standard deviation is `fraction` of the box's side along that axis (x edges: its width, y
// edges: its height), so a far, small box gets proportionally the same noise as a near one. The
// result is clipped to the image and kept at least min_side pixels a side (inside the image), so
// frames still pass graph::validate. fraction 0 leaves every box untouched. Seeded: one seed,
// one result. Used to test robustness to detector boxes (baselines/box_overlap.hpp) and as a
// training augmentation (train::TrainerOptions::box_jitter).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <utility>

#include "r4d/core/frame.hpp"
#include "r4d/core/random.hpp"

namespace r4d {

inline constexpr double box_noise_max_fraction = 0.5;  // beyond this a box is mostly noise
inline constexpr double box_noise_min_side = 1.0;      // pixels

inline void check_box_noise_fraction(double fraction) {
    require(std::isfinite(fraction) && fraction >= 0 && fraction <= box_noise_max_fraction, "box_noise",
            "fraction must be in [0, ", box_noise_max_fraction, "], got ", fraction);
}

// One jittered box inside a width x height image.
inline Box2D jitter_box(const Box2D& b, double fraction, int width, int height, Rng& rng) {
    check_box_noise_fraction(fraction);
    require(width >= box_noise_min_side && height >= box_noise_min_side, "jitter_box", "image size ",
            width, " x ", height, " is below ", box_noise_min_side, " pixel a side");
    if (fraction == 0) return b;
    // One axis: both edges moved, clipped to [0, size], widened about its centre to min_side.
    const auto axis = [&](double lo, double hi, double size) {
        const double sd = fraction * (hi - lo);
        double a = std::clamp(lo + sd * rng.normal(), 0.0, size);
        double z = std::clamp(hi + sd * rng.normal(), 0.0, size);
        if (a > z) std::swap(a, z);
        if (z - a < box_noise_min_side) {
            const double c = std::clamp(0.5 * (a + z), 0.5 * box_noise_min_side, size - 0.5 * box_noise_min_side);
            a = c - 0.5 * box_noise_min_side, z = c + 0.5 * box_noise_min_side;
        }
        return std::pair{a, z};
    };
    const auto [x1, x2] = axis(b.x1(), b.x2(), width);
    const auto [y1, y2] = axis(b.y1(), b.y2(), height);
    return {x1, y1, x2, y2, "jitter_box"};
}

// Jitters every target and reference box of `frames` in place, in frame order.
inline void apply_box_noise(std::span<Frame> frames, double fraction, std::uint64_t seed) {
    check_box_noise_fraction(fraction);
    if (fraction == 0) return;
    Rng rng(seed);
    for (Frame& f : frames) {
        for (Target& t : f.targets) t.box = jitter_box(t.box, fraction, f.width, f.height, rng);
        for (Reference& r : f.references) r.box = jitter_box(r.box, fraction, f.width, f.height, rng);
    }
}

}  // namespace r4d
