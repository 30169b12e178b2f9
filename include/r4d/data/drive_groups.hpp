#pragma once
// Drive-disjoint splits of KITTI object frames.
//
// KITTI's object frames are samples of a few dozen drives, and frames of one drive show the same
// vehicles a few metres apart, with the same labelled dimensions. A split that puts frames of one
// drive on both sides rewards memorising (an every-5th-id split lets a 1-nearest-neighbour
// memoriser gain ~30 points of "< 10 %"). The frame-to-drive mapping is not in the object data,
// so it is recovered from the labels:
//
//   two frames are linked when they share at least `min_shared` labelled objects with identical
//   class and dimensions (h, w, l) under an identical camera projection P2 (P2 differs between
//   recording days); the connected components approximate drives.
//
// On KITTI's train split this gives 781 groups (issue 13 of this project reports that, on the
// val labels this repository does not hold, the linking never joins a frame of the standard
// train split to one of val). Groups are then dealt into k folds, balanced by a per-frame weight
// (the pseudo long-range targets: what is evaluated), largest group first into the lightest fold.
#include <algorithm>
#include <array>
#include <cstdint>
#include <map>
#include <numeric>
#include <span>
#include <string>
#include <tuple>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/data/pseudo_long_range.hpp"
#include "r4d/io/kitti.hpp"

namespace r4d::data {

// The group of every frame, numbered 0, 1, ... in order of first appearance.
inline std::vector<int> drive_groups(std::span<const kitti::FrameRecord> frames, int min_shared = 2) {
    require(min_shared >= 1, "data::drive_groups", "min_shared must be >= 1, got ", min_shared);
    // An object's identity: P2 (12 numbers), class, h, w, l, as parsed from the text.
    using Key = std::tuple<std::array<double, 12>, std::string, double, double, double>;
    std::map<Key, std::vector<int>> frames_of;
    for (int f = 0; f < static_cast<int>(frames.size()); ++f) {
        std::array<double, 12> p2{};
        const auto& P = frames[f].calib.p2.P();
        for (int i = 0; i < 12; ++i) p2[i] = P(i / 4, i % 4);
        for (const Object3D& o : frames[f].labels) {
            if (o.is_dont_care()) continue;
            auto& list = frames_of[Key{p2, o.type, o.height, o.width, o.length}];
            if (list.empty() || list.back() != f) list.push_back(f);  // a frame counts once per identity
        }
    }
    std::map<std::pair<int, int>, int> shared;  // (frame a < frame b) -> identities both hold
    for (const auto& [key, list] : frames_of)
        for (std::size_t a = 0; a < list.size(); ++a)
            for (std::size_t b = a + 1; b < list.size(); ++b) ++shared[{list[a], list[b]}];

    std::vector<int> parent(frames.size());
    std::iota(parent.begin(), parent.end(), 0);
    const auto root = [&](int x) {
        while (parent[x] != x) x = parent[x] = parent[parent[x]];
        return x;
    };
    for (const auto& [pair, count] : shared)
        if (count >= min_shared) {
            const int a = root(pair.first), b = root(pair.second);
            parent[std::max(a, b)] = std::min(a, b);
        }
    std::vector<int> group(frames.size(), -1), number(frames.size(), -1);
    int groups = 0;
    for (std::size_t f = 0; f < frames.size(); ++f) {
        int& n = number[static_cast<std::size_t>(root(static_cast<int>(f)))];
        if (n < 0) n = groups++;
        group[f] = n;
    }
    return group;
}

// The fold (0 .. folds-1) of every frame: whole groups, balanced by the summed `weight` of their
// frames (ties: fewer frames, then the lower fold). Deterministic.
inline std::vector<int> group_folds(std::span<const int> group, std::span<const double> weight, int folds) {
    const char* where = "data::group_folds";
    require(folds >= 2, where, "need at least 2 folds, got ", folds);
    require(group.size() == weight.size(), where, group.size(), " groups but ", weight.size(), " weights");
    const int groups = group.empty() ? 0 : *std::max_element(group.begin(), group.end()) + 1;
    require(groups >= folds, where, "only ", groups, " group(s) for ", folds, " folds");
    std::vector<double> group_weight(static_cast<std::size_t>(groups), 0.0);
    std::vector<int> group_frames(static_cast<std::size_t>(groups), 0);
    for (std::size_t f = 0; f < group.size(); ++f) {
        require(group[f] >= 0 && weight[f] >= 0, where, "frame ", f, ": negative group or weight");
        group_weight[static_cast<std::size_t>(group[f])] += weight[f];
        ++group_frames[static_cast<std::size_t>(group[f])];
    }
    std::vector<int> order(static_cast<std::size_t>(groups));
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) {
        return std::tie(group_weight[a], group_frames[a], b) > std::tie(group_weight[b], group_frames[b], a);
    });
    std::vector<double> fold_weight(static_cast<std::size_t>(folds), 0.0);
    std::vector<int> fold_frames(static_cast<std::size_t>(folds), 0), fold_of_group(static_cast<std::size_t>(groups));
    for (int g : order) {
        int best = 0;
        for (int k = 1; k < folds; ++k)
            if (std::tie(fold_weight[k], fold_frames[k]) < std::tie(fold_weight[best], fold_frames[best])) best = k;
        fold_of_group[static_cast<std::size_t>(g)] = best;
        fold_weight[static_cast<std::size_t>(best)] += group_weight[g];
        fold_frames[static_cast<std::size_t>(best)] += group_frames[g];
    }
    std::vector<int> fold(group.size());
    for (std::size_t f = 0; f < group.size(); ++f) fold[f] = fold_of_group[static_cast<std::size_t>(group[f])];
    return fold;
}

// A split's frames with their drive group and fold, the folds balanced by the rule's targets:
// what `r4d-kitti splits` writes and what a single train -> eval run validates on.
struct DriveFolds {
    std::vector<kitti::FrameRecord> records;  // every frame of the split, in its order
    std::vector<int> group, fold;             // per record
};

inline DriveFolds drive_folds(const kitti::Dataset& dataset, const PseudoLongRangeRule& rule, int folds,
                              int min_shared = 2) {
    DriveFolds d;
    for (kitti::FrameRecord r : dataset) d.records.push_back(std::move(r));
    d.group = drive_groups(d.records, min_shared);
    std::vector<double> targets(d.records.size(), 0.0);
    for (std::size_t i = 0; i < d.records.size(); ++i)
        for (const Object3D& o : d.records[i].labels) targets[i] += rule.is_target(o) ? 1.0 : 0.0;
    d.fold = group_folds(d.group, targets, folds);
    return d;
}

}  // namespace r4d::data
