#pragma once
// The target-reference graph of a batch of frames: every target linked to its K best references
// of the same frame. Pairs are stored grouped by target (the pairs of target t are the rows
// [pair_offsets[t], pair_offsets[t + 1]) ), the layout every set operation of r4d expects.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "r4d/core/frame.hpp"

namespace r4d::graph {

// Distances enter networks divided by this scale (metres) and leave them multiplied by it.
inline constexpr double default_distance_scale = 100.0;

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

// The object classes features tell apart (KITTI's vehicle classes, which the synthetic world
// uses too); any other or missing class name is `other`.
inline constexpr int object_class_count = 4;
inline int object_class(std::string_view type) {
    if (type == "Car") return 0;
    if (type == "Van") return 1;
    if (type == "Truck") return 2;
    return 3;
}

struct Graph {
    int frames = 0;
    std::vector<int> frame_width, frame_height;  // per frame
    std::vector<double> frame_fx, frame_cx, frame_cy;  // per frame: focal length and principal point (pixels)

    std::vector<Box2D> target_box;
    std::vector<int> target_frame;
    std::vector<int> target_class;  // object_class of the target's type

    std::vector<Box2D> ref_box;
    std::vector<int> ref_frame;
    std::vector<int> ref_class;
    std::vector<double> ref_distance;
    std::vector<ReferenceKind> ref_kind;
    std::vector<double> ref_confidence;
    std::vector<PastObservation> ref_past;  // per reference; track -1 where it is no past observation
    std::vector<int> target_track;          // per target; -1 where it has no track

    std::vector<int> pair_target, pair_ref;  // one entry per pair, grouped by target
    std::vector<int> pair_offsets;           // size targets() + 1
    // Reference distance as the pair sees it: the reference's distance plus the distance
    // augmentation offset of the pair's target (zero at evaluation).
    std::vector<double> pair_ref_distance;

    int targets() const { return static_cast<int>(target_box.size()); }
    int references() const { return static_cast<int>(ref_box.size()); }
    int pairs() const { return static_cast<int>(pair_target.size()); }
    int pairs_of(int t) const { return pair_offsets[t + 1] - pair_offsets[t]; }

    std::vector<int> candidates;  // build's scratch: kept so rebuilding allocates nothing
};

namespace detail {
// Throws r4d::Error("frame '<id>'[ <what> <index>]", parts...) unless ok; the place is spelled
// out only on failure, so checking a valid frame allocates nothing.
template <class... Parts>
void check_frame(bool ok, const Frame& f, std::string_view what, std::size_t index, Parts&&... parts) {
    if (ok) return;
    std::string where = "frame '" + f.id + "'";
    if (!what.empty()) where += " " + std::string(what) + " " + std::to_string(index);
    throw Error(where, r4d::detail::concat(std::forward<Parts>(parts)...));
}

inline void check_reference(const Frame& f, std::size_t i) {
    const Reference& r = f.references[i];
    check_frame(std::isfinite(r.distance) && r.distance > 0, f, "reference", i,
                "reference distance must be finite and positive, got ", r.distance);
    check_frame(r.distance <= 1e5, f, "reference", i, "reference distance ", r.distance, " m is beyond 100 km");
    check_frame(std::isfinite(r.confidence) && r.confidence >= 0 && r.confidence <= 1, f, "reference", i,
                "reference confidence must be in [0, 1], got ", r.confidence);
    check_frame(static_cast<int>(r.kind) >= 0 && static_cast<int>(r.kind) < max_reference_kinds, f, "reference", i,
                "reference kind ", static_cast<int>(r.kind), " is not a kind (0 to ", max_reference_kinds - 1,
                ": r4d::reference_kind names one)");
    if (r.past) {
        const PastObservation& p = *r.past;
        check_frame(std::isfinite(p.age) && p.age >= 0 && p.age <= 1e5, f, "reference", i,
                    "a past observation's age must be finite and in [0, 1e5] s, got ", p.age);
        check_frame(std::isfinite(p.ego_advance) && std::abs(p.ego_advance) <= 1e5, f, "reference", i,
                    "a past observation's ego advance must be finite and within 100 km, got ", p.ego_advance);
        check_frame(std::isfinite(p.spread) && p.spread >= 0 && p.spread <= 1e5, f, "reference", i,
                    "a past observation's spread must be finite and in [0, 1e5] m, got ", p.spread);
        check_frame(p.track >= 0, f, "reference", i, "a past observation needs its track id, got ", p.track);
    }
}
}  // namespace detail

// Checks what an estimator needs of a frame: a positive image size, matching the image and depth
// when present, and boxes with positive area that overlap the image. Throws r4d::Error naming the
// frame and the offending box.
inline void validate(const Frame& f) {
    using detail::check_frame;
    check_frame(f.width > 0 && f.height > 0, f, "", 0, "image size must be positive, got ", f.width, " x ", f.height);
    check_frame(f.width <= 100000 && f.height <= 100000, f, "", 0, "image size ", f.width, " x ", f.height,
                " exceeds 100000 pixels a side");
    check_frame(f.targets.size() <= max_targets_per_frame, f, "", 0, f.targets.size(),
                " targets: over the limit of ", max_targets_per_frame, " per frame");
    check_frame(f.references.size() <= max_references_per_frame, f, "", 0, f.references.size(),
                " references: over the limit of ", max_references_per_frame, " per frame");
    // The camera enters the box features (focal length, principal point): bounded like the boxes.
    const double span = 10.0 * std::max(f.width, f.height);
    check_frame(f.camera.fx() <= 1e6 && std::abs(f.camera.cx()) <= span && std::abs(f.camera.cy()) <= span, f, "", 0,
                "camera focal length ", f.camera.fx(), " or principal point (", f.camera.cx(), ", ", f.camera.cy(),
                ") is out of range (focal length up to 1e6 pixels, principal point within ten image sizes)");
    if (f.image) {
        check_frame(f.image->dimension() == 3 && static_cast<int>(f.image->shape()[0]) == f.height &&
                        static_cast<int>(f.image->shape()[1]) == f.width,
                    f, "", 0, "image is ", f.image->shape()[1], " x ", f.image->shape()[0], " but the frame says ",
                    f.width, " x ", f.height);
    }
    if (f.depth) {
        check_frame(static_cast<int>(f.depth->shape()[0]) == f.height &&
                        static_cast<int>(f.depth->shape()[1]) == f.width,
                    f, "", 0, "depth image size does not match the frame size");
    }
    // Sizes below a thousandth of a pixel or corners beyond ten image sizes would overflow the
    // float features (log of the size, inverse height) of the networks.
    const double reach = 10.0 * std::max(f.width, f.height);
    const auto check_box = [&](const Box2D& b, std::string_view what, std::size_t i) {
        check_frame(b.width() >= 1e-3 && b.height() >= 1e-3, f, "", 0, what, " ", i, " has zero area (", b.x1(),
                    ", ", b.y1(), ", ", b.x2(), ", ", b.y2(), ")");
        check_frame(b.x2() > 0 && b.y2() > 0 && b.x1() < f.width && b.y1() < f.height, f, "", 0, what, " ", i,
                    " lies outside the ", f.width, " x ", f.height, " image");
        check_frame(b.x1() > -reach && b.y1() > -reach && b.x2() < reach && b.y2() < reach, f, "", 0, what, " ", i,
                    " (", b.x1(), ", ", b.y1(), ", ", b.x2(), ", ", b.y2(),
                    ") reaches more than ten image sizes beyond the image");
    };
    for (std::size_t i = 0; i < f.targets.size(); ++i) check_box(f.targets[i].box, "target", i);
    for (std::size_t i = 0; i < f.references.size(); ++i) {
        check_box(f.references[i].box, "reference", i);
        detail::check_reference(f, i);
    }
}

// Builds the graph of a batch of frames into g, reusing its buffers (no allocation once they
// have grown to the batch's size). `offsets` (one per target of the batch, in order, or empty) is
// the distance augmentation: added to every reference distance that target sees.
inline void build(std::span<const Frame* const> frames, const GraphOptions& options, std::span<const double> offsets,
                  Graph& g) {
    require(options.max_refs >= 0, "graph::build", "max_refs must be >= 0, got ", options.max_refs);
    std::size_t targets = 0;
    for (const Frame* f : frames) targets += f->targets.size();
    require(offsets.empty() || offsets.size() == targets, "graph::build", "got ", offsets.size(),
            " augmentation offsets for ", targets, " targets");
    for (const Frame* f : frames) validate(*f);  // before g changes: a bad batch leaves g as it was
    for (auto* v : {&g.frame_width, &g.frame_height, &g.target_frame, &g.target_class, &g.ref_frame, &g.ref_class,
                    &g.pair_target, &g.pair_ref, &g.pair_offsets, &g.candidates})
        v->clear();
    for (auto* v : {&g.frame_fx, &g.frame_cx, &g.frame_cy, &g.ref_distance, &g.ref_confidence, &g.pair_ref_distance})
        v->clear();
    g.target_box.clear();
    g.ref_box.clear();
    g.ref_kind.clear();
    g.ref_past.clear();
    g.target_track.clear();
    g.frames = static_cast<int>(frames.size());
    g.pair_offsets.push_back(0);
    auto& candidates = g.candidates;
    for (int fi = 0; fi < g.frames; ++fi) {
        const Frame& f = *frames[fi];
        g.frame_width.push_back(f.width);
        g.frame_height.push_back(f.height);
        g.frame_fx.push_back(f.camera.fx());
        g.frame_cx.push_back(f.camera.cx());
        g.frame_cy.push_back(f.camera.cy());
        const int ref_base = g.references();
        for (const Reference& r : f.references) {
            g.ref_box.push_back(r.box);
            g.ref_frame.push_back(fi);
            g.ref_class.push_back(object_class(r.type));
            g.ref_distance.push_back(r.distance);
            g.ref_kind.push_back(r.kind);
            g.ref_confidence.push_back(r.confidence);
            g.ref_past.push_back(r.past.value_or(PastObservation{}));
        }
        for (const Target& t : f.targets) {
            const int ti = g.targets();
            g.target_box.push_back(t.box);
            g.target_frame.push_back(fi);
            g.target_class.push_back(object_class(t.type));
            g.target_track.push_back(t.track);
            // A past observation is a reference of its own track's target only: another track's
            // past says nothing of this target that the present references do not.
            candidates.clear();
            for (int j = 0; j < static_cast<int>(f.references.size()); ++j)
                if (const auto& past = f.references[std::size_t(j)].past; !past || past->track == t.track)
                    candidates.push_back(j);
            const auto keep = std::min<std::size_t>(candidates.size(), static_cast<std::size_t>(options.max_refs));
            if (options.selection == Selection::nearest_in_image) {
                const auto d2 = [&](int j) {
                    const Box2D& b = f.references[j].box;
                    const double dx = b.center_x() - t.box.center_x(), dy = b.center_y() - t.box.center_y();
                    return dx * dx + dy * dy;
                };
                // Ties keep the frame's order (std::sort with the index as tie-break: no scratch
                // buffer, unlike std::stable_sort).
                std::sort(candidates.begin(), candidates.end(), [&](int a, int b) {
                    const double da = d2(a), db = d2(b);
                    return da < db || (da == db && a < b);
                });
            } else if (options.selection == Selection::highest_confidence) {
                std::sort(candidates.begin(), candidates.end(), [&](int a, int b) {
                    const double ca = f.references[a].confidence, cb = f.references[b].confidence;
                    return ca > cb || (ca == cb && a < b);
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
}

inline Graph build(std::span<const Frame* const> frames, const GraphOptions& options,
                   std::span<const double> offsets = {}) {
    Graph g;
    build(frames, options, offsets, g);
    return g;
}

inline Graph build(const Frame& frame, const GraphOptions& options, std::span<const double> offsets = {}) {
    const Frame* p = &frame;
    return build(std::span<const Frame* const>(&p, 1), options, offsets);
}

}  // namespace r4d::graph
