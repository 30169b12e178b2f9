#pragma once
// Geometric inputs of the pair and node extractors, in normalised image coordinates (divided by
// the frame's width and height) so that the image size does not matter.
#include <algorithm>
#include <cmath>
#include <span>
#include <vector>

#include "r4d/core/tensor.hpp"
#include "r4d/graph/graph.hpp"

namespace r4d::graph {

// A kind's slot in the pair features' one-hot: lidar, radar, map, and one for `other` and every
// user kind (core/frame.hpp).
inline int kind_slot(ReferenceKind k) { return std::min(static_cast<int>(k), static_cast<int>(ReferenceKind::other)); }

// Per pair: target centre (2), reference centre (2), shift (2), target size (2), reference size
// (2), relative scale log(h_t / h_r), log(w_t / w_r) (2), reference distance / scale (1), the
// reference kind as a one-hot (reference_kind_count).
inline constexpr int geo_feature_count = 13 + reference_kind_count;

inline Matrix geo_features(const Graph& g, double distance_scale = default_distance_scale) {
    Matrix x(g.pairs(), geo_feature_count);
    for (int p = 0; p < g.pairs(); ++p) {
        const Box2D& t = g.target_box[g.pair_target[p]];
        const Box2D& r = g.ref_box[g.pair_ref[p]];
        const int f = g.target_frame[g.pair_target[p]];
        const double W = g.frame_width[f], H = g.frame_height[f];
        const double v[13] = {t.center_x() / W,
                              t.center_y() / H,
                              r.center_x() / W,
                              r.center_y() / H,
                              (r.center_x() - t.center_x()) / W,
                              (r.center_y() - t.center_y()) / H,
                              t.width() / W,
                              t.height() / H,
                              r.width() / W,
                              r.height() / H,
                              std::log(t.height() / r.height()),
                              std::log(t.width() / r.width()),
                              g.pair_ref_distance[p] / distance_scale};
        for (int k = 0; k < 13; ++k) x(p, k) = static_cast<float>(v[k]);
        const int kind = kind_slot(g.ref_kind[g.pair_ref[p]]);
        for (int k = 0; k < reference_kind_count; ++k) x(p, 13 + k) = kind == k ? 1.0f : 0.0f;
    }
    return x;
}

// Per box, its size in camera terms (f: the frame's focal length), so that it transfers between
// cameras, and its class:
//   f / h / 100, f / w / 100   the distance (hm) at which a 1 m object would be that tall, wide
//   log(f / h), log(f / w)     the same, in logs (distance = size x f / pixels: a sum in logs)
//   the object class, one-hot (object_class_count)
// Only the size: with the box's position in the image as well, the networks memorised KITTI's
// parked vehicles (one drive, one place) and lost 6-8 points of "< 10 %" on drive-disjoint folds.
inline constexpr int box_feature_count = 4 + object_class_count;

inline Matrix box_features(std::span<const Box2D> boxes, std::span<const int> frame_of, std::span<const int> classes,
                           const Graph& g) {
    Matrix x(static_cast<Eigen::Index>(boxes.size()), box_feature_count);
    for (std::size_t i = 0; i < boxes.size(); ++i) {
        const Box2D& b = boxes[i];
        const double f = g.frame_fx[frame_of[i]];
        const double v[4] = {f / b.height() / 100.0, f / b.width() / 100.0, std::log(f / b.height()),
                             std::log(f / b.width())};
        const auto row = static_cast<Eigen::Index>(i);
        for (int k = 0; k < 4; ++k) x(row, k) = static_cast<float>(v[k]);
        for (int k = 0; k < object_class_count; ++k) x(row, 4 + k) = classes[i] == k ? 1.0f : 0.0f;
    }
    return x;
}

// Per pair, the geo-distance cues in ratios and logs (GeoRatio): a target's distance is roughly
// the reference's distance times the ratio of their box sizes, a product that an MLP learns
// badly from raw pixels but easily as a sum of logs; and a reference's distance times its bottom
// edge's viewing angle is the camera's height above the reference's ground (the ground plane
// that references calibrate).
//   log(h_r / h_t), log(w_r / w_t)           relative scale
//   d_r / s, d_r h_r / (h_t s), d_r w_r / (w_t s)   reference distance and the two ratio
//                                            estimates of the target's (s: distance scale)
//   d_r (y_bottom,r - c_y) / f               camera height above the reference's ground (m)
//   (y_bottom,t - c_y) / f, (y_bottom,r - c_y) / f, (x_t - x_r) / f   viewing angles
//   the reference's class and kind, one-hot
inline constexpr int geo_ratio_feature_count = 9 + object_class_count + reference_kind_count;

inline Matrix geo_ratio_features(const Graph& g, double distance_scale = default_distance_scale) {
    Matrix x(g.pairs(), geo_ratio_feature_count);
    for (int p = 0; p < g.pairs(); ++p) {
        const int ti = g.pair_target[p], ri = g.pair_ref[p];
        const Box2D& t = g.target_box[ti];
        const Box2D& r = g.ref_box[ri];
        const int fi = g.target_frame[ti];
        const double f = g.frame_fx[fi], cy = g.frame_cy[fi];
        const double d = g.pair_ref_distance[p];
        const double height_ratio = r.height() / t.height(), width_ratio = r.width() / t.width();
        const double v[9] = {std::log(height_ratio),
                             std::log(width_ratio),
                             d / distance_scale,
                             d * height_ratio / distance_scale,
                             d * width_ratio / distance_scale,
                             d * (r.y2() - cy) / f,
                             (t.y2() - cy) / f,
                             (r.y2() - cy) / f,
                             (t.center_x() - r.center_x()) / f};
        for (int k = 0; k < 9; ++k) x(p, k) = static_cast<float>(v[k]);
        for (int k = 0; k < object_class_count; ++k) x(p, 9 + k) = g.ref_class[ri] == k ? 1.0f : 0.0f;
        const int kind = kind_slot(g.ref_kind[ri]);
        for (int k = 0; k < reference_kind_count; ++k) x(p, 9 + object_class_count + k) = kind == k ? 1.0f : 0.0f;
    }
    return x;
}

// Per pair, what the reference's source says of it (ReferenceConfidence): its confidence and its
// kind, one-hot over every kind a process can have (max_reference_kinds: user kinds included).
inline constexpr int reference_confidence_feature_count = 1 + max_reference_kinds;

inline Matrix reference_confidence_features(const Graph& g, double /*distance_scale*/ = default_distance_scale) {
    Matrix x = Matrix::Zero(g.pairs(), reference_confidence_feature_count);
    for (int p = 0; p < g.pairs(); ++p) {
        const int r = g.pair_ref[p];
        x(p, 0) = static_cast<float>(g.ref_confidence[r]);
        x(p, 1 + static_cast<int>(g.ref_kind[r])) = 1.0f;
    }
    return x;
}

// Per pair, what a reference that is an earlier observation of a track (Reference::past) adds
// (TemporalFeatures): for a rigid object the box-size ratio carries the distance across time,
// d_now ~ d_then h_then / h_now, whoever moved; the ego's own motion since tells how much of the
// change is the ego's. The distances here are changes, read from the past's own distance (not the
// pair's, which carries the augmentation offset): with d_then + offset from the pair (GeoRatio),
// the model learns d_now + offset = (d_then + offset) + change, so distance augmentation keeps
// the size-ratio relation instead of breaking it (train/trainer.hpp).
// A past observation pairs only with its own track's target (graph::build); other references get
// zeros.
//   is a past observation, measured (not the model's estimate)
//   log(h_then / h_now), log(w_then / w_now)     the size ratios
//   d_then (h_then / h_now - 1) / s,             the size-ratio rule's change of distance since,
//   d_then (w_then / w_now - 1) / s              by height and by width (which turns with the object)
//   -ego advance / s                             the change had the object stood still
//   log(1 + age / 1 s), spread / d_then          how old, how uncertain
inline constexpr int temporal_feature_count = 9;

inline Matrix temporal_features(const Graph& g, double distance_scale = default_distance_scale) {
    Matrix x = Matrix::Zero(g.pairs(), temporal_feature_count);
    for (int p = 0; p < g.pairs(); ++p) {
        const int ti = g.pair_target[p], ri = g.pair_ref[p];
        const PastObservation& o = g.ref_past[ri];
        if (o.track < 0) continue;  // not a past observation: all zero
        const Box2D& t = g.target_box[ti];
        const Box2D& r = g.ref_box[ri];
        const double then = g.ref_distance[ri];
        const double height_ratio = r.height() / t.height(), width_ratio = r.width() / t.width();
        const double v[temporal_feature_count] = {1.0,
                                                  o.measured ? 1.0 : 0.0,
                                                  std::log(height_ratio),
                                                  std::log(width_ratio),
                                                  then * (height_ratio - 1.0) / distance_scale,
                                                  then * (width_ratio - 1.0) / distance_scale,
                                                  -o.ego_advance / distance_scale,
                                                  std::log1p(o.age),
                                                  o.spread / then};
        for (int k = 0; k < temporal_feature_count; ++k) x(p, k) = static_cast<float>(v[k]);
    }
    return x;
}

// The union box of every pair (the paper's union-box ROI), into u (its buffer reused).
inline void union_boxes(const Graph& g, std::vector<Box2D>& u) {
    u.clear();
    for (int p = 0; p < g.pairs(); ++p) u.push_back(g.target_box[g.pair_target[p]].united(g.ref_box[g.pair_ref[p]]));
}

}  // namespace r4d::graph
