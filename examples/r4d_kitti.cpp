// r4d-kitti: facts about a KITTI split under the pseudo long-range rule, as one JSON object.
//
//   r4d-kitti stats --root DIR --split NAME_OR_FILE [--cutoff 40] [--classes Car,Van,Truck]
//
// Exit codes: 0 success, 1 bad data (r4d::Error), 2 bad arguments.
#include <r4d/data/pseudo_long_range.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <exception>
#include <iostream>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace {

using json = nlohmann::ordered_json;  // keys in the order written

constexpr const char* usage =
    "usage: r4d-kitti stats --root DIR --split NAME_OR_FILE [--cutoff METRES] [--classes A,B,...]\n"
    "\n"
    "Prints one JSON object describing the split under the pseudo long-range rule of R4D:\n"
    "targets are objects of the classes at z >= cutoff, references the other objects of the\n"
    "classes at 0 < z < cutoff; frames without a target are dropped.\n"
    "\n"
    "  --root DIR       KITTI root with label_2/, calib/ and ImageSets/\n"
    "  --split S        a name (train -> DIR/ImageSets/train.txt) or an image-set file path\n"
    "  --cutoff M       LiDAR range in metres (default 40)\n"
    "  --classes LIST   comma-separated vehicle classes for targets and references\n"
    "                   (default Car,Van,Truck)\n";

struct UsageError {
    std::string message;
};

struct Options {
    std::string root, split;
    r4d::data::PseudoLongRangeRule rule;
};

std::vector<std::string> split_list(std::string_view list) {
    std::vector<std::string> items;
    while (true) {
        const std::size_t comma = list.find(',');
        const std::string_view item = list.substr(0, comma);
        if (item.empty()) throw UsageError{"--classes: empty class name in '" + std::string(list) + "'"};
        items.emplace_back(item);
        if (comma == std::string_view::npos) return items;
        list.remove_prefix(comma + 1);
    }
}

Options parse_stats_options(int argc, char** argv) {
    Options o;
    for (int i = 2; i < argc; ++i) {
        const std::string_view flag = argv[i];
        if (i + 1 >= argc) throw UsageError{std::string(flag) + ": missing value (or unknown option)"};
        const std::string_view value = argv[++i];
        if (flag == "--root") o.root = value;
        else if (flag == "--split") o.split = value;
        else if (flag == "--cutoff") {
            double cutoff = 0;
            const auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), cutoff);
            if (ec != std::errc() || end != value.data() + value.size() || !std::isfinite(cutoff) || cutoff <= 0)
                throw UsageError{"--cutoff: expected a positive number of metres, got '" + std::string(value) + "'"};
            o.rule.cutoff = cutoff;
        } else if (flag == "--classes") {
            o.rule.target_classes = o.rule.reference_classes = split_list(value);
        } else
            throw UsageError{"unknown option '" + std::string(flag) + "'"};
    }
    if (o.root.empty()) throw UsageError{"--root is required"};
    if (o.split.empty()) throw UsageError{"--split is required"};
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

}  // namespace

int main(int argc, char** argv) {
    const std::string_view command = argc > 1 ? argv[1] : "";
    if (command == "--help" || command == "-h" || command == "help") {
        std::cout << usage;
        return 0;
    }
    try {
        if (command != "stats") throw UsageError{command.empty() ? "missing command" : "unknown command '" + std::string(command) + "'"};
        for (int i = 2; i < argc; ++i)
            if (std::string_view(argv[i]) == "--help") {
                std::cout << usage;
                return 0;
            }
        std::cout << stats(parse_stats_options(argc, argv)).dump(2) << '\n';
        return 0;
    } catch (const UsageError& e) {
        std::cerr << "r4d-kitti: " << e.message << "\n\n" << usage;
        return 2;
    } catch (const r4d::Error& e) {
        std::cerr << "r4d-kitti: " << e.what() << '\n';
        return 1;
    } catch (const std::exception& e) {  // e.g. a filesystem error from the operating system
        std::cerr << "r4d-kitti: " << e.what() << '\n';
        return 1;
    }
}
