#pragma once
// The target-reference graph of a batch of frames: every target linked to its K best references
// of the same frame. Pairs are stored grouped by target (the pairs of target t are the rows
// [pair_offsets[t], pair_offsets[t + 1]) ), the layout every set operation of r4d expects.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <span>
#include <string>
#include <vector>

#include "r4d/core/frame.hpp"

namespace r4d::graph {

// How a target's references are chosen when it has more than max_refs.
enum class Selection {
    nearest_in_image,  // smallest distance between box centres, in pixels (the default)
    highest_confidence,
    first,             // in the order the frame lists them
};

struct GraphOptions {
    int max_refs = 50;  // the paper uses up to 50
    Selection selection = Selection::nearest_in_image;
};

struct Graph {
    int frames = 0;
    std::vector<int> frame_width, frame_height;  // per frame

    std::vector<Box2D> target_box;
    std::vector<int> target_frame;

    std::vector<Box2D> ref_box;
    std::vector<int> ref_frame;
    std::vector<double> ref_distance;
    std::vector<ReferenceKind> ref_kind;
    std::vector<double> ref_confidence;

    std::vector<int> pair_target, pair_ref;  // one entry per pair, grouped by target
    std::vector<int> pair_offsets;           // size targets() + 1
    // Reference distance as the pair sees it: the reference's distance plus the distance
    // augmentation offset of the pair's target (zero at evaluation).
    std::vector<double> pair_ref_distance;

    int targets() const { return static_cast<int>(target_box.size()); }
    int references() const { return static_cast<int>(ref_box.size()); }
    int pairs() const { return static_cast<int>(pair_target.size()); }
    int pairs_of(int t) const { return pair_offsets[t + 1] - pair_offsets[t]; }
};

namespace detail {
inline void check_reference(const Reference& r, const std::string& where) {
    require(std::isfinite(r.distance) && r.distance > 0, where, "reference distance must be finite and positive, got ",
            r.distance);
    require(r.distance <= 1e5, where, "reference distance ", r.distance, " m is beyond 100 km");
    require(std::isfinite(r.confidence) && r.confidence >= 0 && r.confidence <= 1, where,
            "reference confidence must be in [0, 1], got ", r.confidence);
}
}  // namespace detail

// Checks what an estimator needs of a frame: a positive image size, matching the image and depth
// when present, and boxes with positive area that overlap the image. Throws r4d::Error naming the
// frame and the offending box.
inline void validate(const Frame& f) {
    const std::string where = "frame '" + f.id + "'";
    require(f.width > 0 && f.height > 0, where, "image size must be positive, got ", f.width, " x ", f.height);
    require(f.width <= 100000 && f.height <= 100000, where, "image size ", f.width, " x ", f.height,
            " exceeds 100000 pixels a side");
    if (f.image) {
        require(f.image->dimension() == 3 && static_cast<int>(f.image->shape()[0]) == f.height &&
                    static_cast<int>(f.image->shape()[1]) == f.width,
                where, "image is ", f.image->shape()[1], " x ", f.image->shape()[0], " but the frame says ", f.width,
                " x ", f.height);
    }
    if (f.depth) {
        require(static_cast<int>(f.depth->shape()[0]) == f.height && static_cast<int>(f.depth->shape()[1]) == f.width,
                where, "depth image size does not match the frame size");
    }
    // Sizes below a thousandth of a pixel or corners beyond ten image sizes would overflow the
    // float features (log of the size, inverse height) of the networks.
    const double reach = 10.0 * std::max(f.width, f.height);
    const auto check_box = [&](const Box2D& b, const std::string& what) {
        require(b.width() >= 1e-3 && b.height() >= 1e-3, where, what, " has zero area (", b.x1(), ", ", b.y1(), ", ",
                b.x2(), ", ", b.y2(), ")");
        require(b.x2() > 0 && b.y2() > 0 && b.x1() < f.width && b.y1() < f.height, where, what,
                " lies outside the ", f.width, " x ", f.height, " image");
        require(b.x1() > -reach && b.y1() > -reach && b.x2() < reach && b.y2() < reach, where, what, " (", b.x1(), ", ",
                b.y1(), ", ", b.x2(), ", ", b.y2(), ") reaches more than ten image sizes beyond the image");
    };
    for (std::size_t i = 0; i < f.targets.size(); ++i) check_box(f.targets[i].box, "target " + std::to_string(i));
    for (std::size_t i = 0; i < f.references.size(); ++i) {
        check_box(f.references[i].box, "reference " + std::to_string(i));
        detail::check_reference(f.references[i], where + " reference " + std::to_string(i));
    }
}

// Builds the graph of a batch of frames. `offsets` (one per target of the batch, in order, or
// empty) is the distance augmentation: added to every reference distance that target sees.
inline Graph build(std::span<const Frame* const> frames, const GraphOptions& options,
                   std::span<const double> offsets = {}) {
    require(options.max_refs >= 0, "graph::build", "max_refs must be >= 0, got ", options.max_refs);
    std::size_t targets = 0;
    for (const Frame* f : frames) targets += f->targets.size();
    require(offsets.empty() || offsets.size() == targets, "graph::build", "got ", offsets.size(),
            " augmentation offsets for ", targets, " targets");
    Graph g;
    g.frames = static_cast<int>(frames.size());
    g.pair_offsets.push_back(0);
    std::vector<int> candidates;
    for (int fi = 0; fi < g.frames; ++fi) {
        const Frame& f = *frames[fi];
        validate(f);
        g.frame_width.push_back(f.width);
        g.frame_height.push_back(f.height);
        const int ref_base = g.references();
        for (const Reference& r : f.references) {
            g.ref_box.push_back(r.box);
            g.ref_frame.push_back(fi);
            g.ref_distance.push_back(r.distance);
            g.ref_kind.push_back(r.kind);
            g.ref_confidence.push_back(r.confidence);
        }
        for (const Target& t : f.targets) {
            const int ti = g.targets();
            g.target_box.push_back(t.box);
            g.target_frame.push_back(fi);
            candidates.resize(f.references.size());
            std::iota(candidates.begin(), candidates.end(), 0);
            const auto keep = std::min<std::size_t>(candidates.size(), static_cast<std::size_t>(options.max_refs));
            if (options.selection == Selection::nearest_in_image) {
                const auto d2 = [&](int j) {
                    const Box2D& b = f.references[j].box;
                    const double dx = b.center_x() - t.box.center_x(), dy = b.center_y() - t.box.center_y();
                    return dx * dx + dy * dy;
                };
                std::stable_sort(candidates.begin(), candidates.end(), [&](int a, int b) { return d2(a) < d2(b); });
            } else if (options.selection == Selection::highest_confidence) {
                std::stable_sort(candidates.begin(), candidates.end(), [&](int a, int b) {
                    return f.references[a].confidence > f.references[b].confidence;
                });
            }
            const double offset = offsets.empty() ? 0.0 : offsets[static_cast<std::size_t>(ti)];
            for (std::size_t k = 0; k < keep; ++k) {
                const int r = ref_base + candidates[k];
                g.pair_target.push_back(ti);
                g.pair_ref.push_back(r);
                g.pair_ref_distance.push_back(g.ref_distance[r] + offset);
            }
            g.pair_offsets.push_back(g.pairs());
        }
    }
    return g;
}

inline Graph build(const Frame& frame, const GraphOptions& options, std::span<const double> offsets = {}) {
    const Frame* p = &frame;
    return build(std::span<const Frame* const>(&p, 1), options, offsets);
}

}  // namespace r4d::graph
