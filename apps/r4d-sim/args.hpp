#pragma once
// r4d-sim's arguments (apps/common/args.hpp parses them; the fuzzer, fuzz/tool_args.cpp, parses with
// the same declarations).
#include <cstdint>
#include <limits>

#include "common/args.hpp"

namespace r4d_sim {

constexpr const char* usage =
    "usage: r4d-sim --out DIR (--frames N | --sequences N [--length 20] [--rate 10]) --seed S\n"
    "               --lighting day|dawn_dusk|night|mixed\n"
    "               [--size WxH] [--lidar-range 40] [--val-fraction 0.2] [--supersample 2]\n"
    "       r4d-sim evaluate-ground DIR\n";

inline const tool::args::Spec& arguments() {
    using namespace tool::args;
    constexpr double int_max = std::numeric_limits<int>::max();
    static const Spec spec{
        "r4d-sim",
        usage,
        {{"",
          {required(path("--out", "DIR", "the dataset folder (KITTI object format)")),
           integer("--frames", "N", 1, int_max, "single frames, as a KITTI object-format root"),
           integer("--sequences", "N", 1, 10000, "drives, as a KITTI tracking-format root"),
           number("--length", "SECONDS", 0.1, 1000, "each drive's length (20)"),
           number("--rate", "HZ", 1, 100, "frames per second of a drive (10)"),
           required(integer("--seed", "S", 0, double(std::numeric_limits<std::uint64_t>::max()))),
           required(choice("--lighting", {"day", "dawn_dusk", "night", "mixed"})),
           size("--size", "WxH", 1, int_max, "the image size"),
           number("--lidar-range", "METRES", -unbounded, unbounded, "LiDAR references nearer than this (40)"),
           number("--val-fraction", "F", 0, 1, "the share of frames (of drives) in the val split (0.2)"),
           integer("--supersample", "N", std::numeric_limits<int>::min(), int_max, "rendering supersampling (2)")},
          {},
          "writes the synthetic long-range world"},
         {"evaluate-ground", {}, {"DIR"}, "the ground-line study on the dataset in DIR"}}};
    return spec;
}

}  // namespace r4d_sim
