#pragma once
// A toy world for estimator tests: per frame a hidden camera scale k (focal length x object
// height, unknown to the model) sets every box height to k / distance, so a target's box alone
// leaves its distance ambiguous while any reference fixes k: d_t = d_r * h_r / h_t.
#include <r4d/core.hpp>

#include <vector>

namespace r4d::test {

inline Frame toy_frame(Rng& rng, int index, int refs, int targets = 2) {
    Frame f;
    f.id = "toy" + std::to_string(index);
    f.width = 320;
    f.height = 96;
    f.camera = Camera::pinhole(300, 300, 160, 48);  // what BoxEmbedding and GeoRatio read
    const double k = rng.uniform(500.0, 1500.0);  // pixels x metres
    const auto box_at = [&](double d) {
        const double h = k / d * 0.1, w = 1.6 * h;
        const double cx = rng.uniform(0.2, 0.8) * f.width, cy = 40 + 200.0 / d;
        return Box2D(cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2);
    };
    for (int t = 0; t < targets; ++t) {
        const double d = rng.uniform(40.0, 120.0);
        f.targets.push_back({box_at(d), "Car", d});
    }
    for (int r = 0; r < refs; ++r) {
        const double d = rng.uniform(8.0, 40.0);
        f.references.push_back({box_at(d), d, ReferenceKind::lidar, 1.0, "Car"});
    }
    return f;
}

inline std::vector<Frame> toy_frames(int n, std::uint64_t seed, int min_refs = 1, int max_refs = 4) {
    Rng rng(seed);
    std::vector<Frame> frames;
    for (int i = 0; i < n; ++i)
        frames.push_back(toy_frame(rng, i, min_refs + static_cast<int>(rng.below(max_refs - min_refs + 1))));
    return frames;
}

}  // namespace r4d::test
