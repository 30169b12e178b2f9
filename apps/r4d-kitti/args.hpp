#pragma once
// r4d-kitti's arguments (apps/common/args.hpp parses them; the fuzzer, fuzz/tool_args.cpp, parses
// with the same declarations).
#include <limits>

#include "common/args.hpp"

namespace r4d_kitti {

constexpr const char* usage =
    "usage: r4d-kitti stats --root DIR --split NAME_OR_FILE [--cutoff METRES] [--classes A,B,...]\n"
    "       r4d-kitti splits --root DIR --split NAME_OR_FILE --out DIR [--folds K] [--min-shared N]\n"
    "\n"
    "stats:\n"
    "Prints one JSON object describing the split under the pseudo long-range rule of R4D:\n"
    "targets are objects of the classes at z >= cutoff, references the other objects of the\n"
    "classes at 0 < z < cutoff; frames without a target are dropped.\n"
    "\n"
    "  --root DIR       KITTI root with label_2/, calib/ and ImageSets/\n"
    "  --split S        a name (train -> DIR/ImageSets/train.txt) or an image-set file path\n"
    "  --cutoff M       LiDAR range in metres (default 40)\n"
    "  --classes LIST   comma-separated vehicle classes for targets and references\n"
    "                   (default Car,Van,Truck)\n"
    "\n"
    "splits: deals the frames of the split into K drive-disjoint folds (OUT/fold_0.txt ...,\n"
    "OUT/groups.txt with each frame's group) and prints a JSON report with a leak check. Two\n"
    "frames are of one drive when they share at least N labelled objects of identical class and\n"
    "dimensions under an identical P2; groups are balanced over the folds by their pseudo\n"
    "long-range targets. The leak check is a 1-nearest-neighbour memoriser (each fold against the\n"
    "others), beside the same memoriser on an every-5th-id split of the same frames.\n"
    "\n"
    "  --out DIR        where the fold files go (created)\n"
    "  --folds K        number of folds (default 5)\n"
    "  --min-shared N   shared objects that link two frames (default 2)\n";

inline const tool::args::Spec& arguments() {
    using namespace tool::args;
    constexpr double int_max = std::numeric_limits<int>::max();
    const Flag root = required(path("--root", "DIR", "KITTI root with label_2/, calib/ and ImageSets/"));
    const Flag split = required(text("--split", "S", "a name (train -> DIR/ImageSets/train.txt) or an image-set file"));
    const Flag cutoff = open_below(number("--cutoff", "METRES", 0, unbounded, "LiDAR range in metres (default 40)"));
    const Flag classes = list("--classes", "A,B,...", {}, "vehicle classes for targets and references (Car,Van,Truck)");
    static const Spec spec{
        "r4d-kitti",
        usage,
        {{"stats", {root, split, cutoff, classes}, {}, "one JSON object describing the split under the pseudo long-range rule"},
         {"splits",
          {root, split, cutoff, classes, required(path("--out", "DIR", "where the fold files go (created)")),
           integer("--folds", "K", 2, int_max, "number of folds (default 5)"),
           integer("--min-shared", "N", 1, int_max, "shared objects that link two frames (default 2)")},
          {},
          "deals the frames of the split into K drive-disjoint folds"}}};
    return spec;
}

}  // namespace r4d_kitti
