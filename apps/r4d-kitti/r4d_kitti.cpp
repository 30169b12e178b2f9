// r4d-kitti: facts about a KITTI split under the pseudo long-range rule, and drive-disjoint
// folds of a split, each as one JSON object.
//
//   r4d-kitti stats --root DIR --split NAME_OR_FILE [--cutoff 40] [--classes Car,Van,Truck]
//   r4d-kitti splits --root DIR --split NAME_OR_FILE --out DIR [--folds 5] [--min-shared 2]
//
// Exit codes: 0 success, 1 bad data (r4d::Error), 2 bad arguments.
#include <r4d/data/drive_groups.hpp>
#include <r4d/data/pseudo_long_range.hpp>
#include <r4d/eval/memoriser.hpp>
#include <r4d/io/atomic_file.hpp>

#include <nlohmann/json.hpp>

#include "args.hpp"
#include "common/tool.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace {

using json = nlohmann::ordered_json;  // keys in the order written

using tool::UsageError;

struct Options {
    std::string root, split, out;
    r4d::data::PseudoLongRangeRule rule;
    int folds = 5, min_shared = 2;
};

Options options(const tool::args::Parsed& a) {
    Options o;
    o.root = a.get("--root");
    o.split = a.get("--split");
    o.out = a.get("--out", "");
    o.rule.cutoff = a.number("--cutoff", o.rule.cutoff);
    if (a.has("--classes")) o.rule.target_classes = o.rule.reference_classes = a.list("--classes");
    o.folds = a.integer<int>("--folds", o.folds);
    o.min_shared = a.integer<int>("--min-shared", o.min_shared);
    return o;
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const std::size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// {min, median, max} of a non-empty list, or nulls.
json summary(const std::vector<double>& v) {
    if (v.empty()) return {{"min", nullptr}, {"median", nullptr}, {"max", nullptr}};
    const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
    return {{"min", *lo}, {"median", median(v)}, {"max", *hi}};
}

// Counts per 10 m bin [lo, lo + 10), from the bin of the nearest target to that of the farthest.
json histogram_10m(const std::vector<double>& distances) {
    std::map<long, long> counts;
    for (double d : distances) ++counts[static_cast<long>(std::floor(d / 10.0))];
    json bins = json::array();
    if (counts.empty()) return bins;
    for (long b = counts.begin()->first; b <= counts.rbegin()->first; ++b)
        bins.push_back({{"lo", 10 * b}, {"hi", 10 * (b + 1)}, {"count", counts.count(b) ? counts[b] : 0}});
    return bins;
}

json stats(const Options& o) {
    const r4d::kitti::Dataset dataset(o.root, o.split);
    const auto frames = r4d::data::build_pseudo_long_range(dataset, o.rule);
    std::vector<double> distances, box_heights;
    std::size_t references = 0, without_references = 0, max_references = 0;
    for (const auto& [frame, labels] : frames) {
        for (const r4d::Target& t : frame.targets) {
            distances.push_back(*t.distance);
            box_heights.push_back(std::round(t.box.height() * 100) / 100);  // labels' 0.01 px
        }
        references += frame.references.size();
        without_references += frame.references.empty();
        max_references = std::max(max_references, frame.references.size());
    }
    json target_distance = summary(distances);
    target_distance["histogram"] = histogram_10m(distances);
    const double mean_references = frames.empty() ? 0.0 : double(references) / double(frames.size());
    return {{"images", frames.size()},
            {"targets", distances.size()},
            {"references", references},
            {"frames_without_references", without_references},
            {"target_distance", target_distance},
            {"references_per_image", {{"mean", mean_references}, {"max", max_references}}},
            {"target_box_height_px", summary(box_heights)},
            {"split", dataset.split_file().string()},
            {"split_frames", dataset.size()},
            {"cutoff", o.rule.cutoff},
            {"classes", o.rule.target_classes}};
}

// The frames of `frames` (per record, absent without a target) whose side is (or, with `other`,
// is not) `k`.
std::vector<r4d::Frame> frames_of_side(const std::vector<std::optional<r4d::Frame>>& frames,
                                       const std::vector<int>& side, int k, bool other) {
    std::vector<r4d::Frame> out;
    for (std::size_t i = 0; i < frames.size(); ++i)
        if (frames[i] && (side[i] == k) != other) out.push_back(*frames[i]);
    return out;
}

// The memoriser's "< 10 %" on side k against the rest (0 when a side has no target).
double memoriser_lt10(const std::vector<std::optional<r4d::Frame>>& frames, const std::vector<int>& side, int k) {
    const auto held = frames_of_side(frames, side, k, false), rest = frames_of_side(frames, side, k, true);
    return held.empty() || rest.empty() ? 0.0 : r4d::eval::memoriser_metrics(rest, held).lt10;
}

json splits(const Options& o) {
    namespace fs = std::filesystem;
    const r4d::kitti::Dataset dataset(o.root, o.split);
    const auto d = r4d::data::drive_folds(dataset, o.rule, o.folds, o.min_shared);
    std::vector<std::optional<r4d::Frame>> frames;  // the pseudo long-range frame of each record
    for (const auto& r : d.records)
        frames.push_back(r4d::data::make_pseudo_long_range_frame(r.id, r.labels, r.calib.p2, o.rule));

    const fs::path out(o.out);
    fs::create_directories(out);
    std::string groups_text;
    std::vector<std::string> fold_text(static_cast<std::size_t>(o.folds));
    for (std::size_t i = 0; i < d.records.size(); ++i) {
        groups_text += d.records[i].id + ' ' + std::to_string(d.group[i]) + '\n';
        fold_text[static_cast<std::size_t>(d.fold[i])] += d.records[i].id + '\n';
    }
    r4d::io::write_text_atomically(out / "groups.txt", groups_text);

    json folds = json::array();
    double memoriser_sum = 0;
    for (int k = 0; k < o.folds; ++k) {
        const fs::path file = out / ("fold_" + std::to_string(k) + ".txt");
        r4d::io::write_text_atomically(file, fold_text[static_cast<std::size_t>(k)]);
        std::size_t n_targets = 0, n_frames = 0;
        std::set<int> groups_here;
        for (std::size_t i = 0; i < d.records.size(); ++i)
            if (d.fold[i] == k) {
                ++n_frames;
                groups_here.insert(d.group[i]);
                n_targets += frames[i] ? frames[i]->targets.size() : 0;
            }
        const double lt10 = memoriser_lt10(frames, d.fold, k);
        memoriser_sum += lt10;
        folds.push_back({{"file", file.string()},
                         {"frames", n_frames},
                         {"groups", groups_here.size()},
                         {"targets", n_targets},
                         {"memoriser_lt10", lt10}});
    }
    // The same memoriser on an every-5th-id split of the same frames: what a leak looks like.
    std::vector<int> every_fifth(d.records.size());
    for (std::size_t i = 0; i < d.records.size(); ++i) every_fifth[i] = (i + 1) % 5 == 0 ? 0 : 1;
    const int groups = *std::max_element(d.group.begin(), d.group.end()) + 1;
    std::vector<int> group_size(static_cast<std::size_t>(groups), 0);
    for (int g : d.group) ++group_size[static_cast<std::size_t>(g)];
    return {{"split", dataset.split_file().string()},
            {"frames", d.records.size()},
            {"groups", groups},
            {"largest_group_frames", *std::max_element(group_size.begin(), group_size.end())},
            {"min_shared", o.min_shared},
            {"folds", folds},
            {"leak_check",
             {{"what", "1-nearest-neighbour memoriser, share of targets with relative error < 10 %"},
              {"group_disjoint_folds_mean", memoriser_sum / o.folds},
              {"every_fifth_id_split", memoriser_lt10(frames, every_fifth, 0)}}}};
}

}  // namespace

int main(int argc, char** argv) {
    return tool::run("r4d-kitti", [&] {
        if (argc > 1 && std::string_view(argv[1]) == "help") {  // r4d-kitti help
            std::cout << r4d_kitti::usage;
            return 0;
        }
        const tool::args::Parsed a = tool::args::parse(r4d_kitti::arguments(), argc, argv);
        if (a.reply) {
            std::cout << *a.reply;
            return 0;
        }
        const Options o = options(a);
        if (a.command == "splits") {
            tool::require_apart(o.out, "--out", tool::root_inputs(o.root), a.help);
            tool::require_output_folder(o.out, "--out", a.help);
        }
        std::cout << (a.command == "stats" ? stats(o) : splits(o)).dump(2) << '\n';
        return 0;
    });
}
