// r4d-sim: writes the synthetic long-range world as a KITTI object-format dataset, and runs the
// ground-line study on one (see docs/sim.md).
#include <r4d/sim/dataset.hpp>
#include <r4d/sim/ground.hpp>

#include "common/tool.hpp"

#include <unistd.h>

#include <algorithm>

#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <string>
#include <string_view>

namespace {

constexpr const char* usage =
    "usage: r4d-sim --out DIR --frames N --seed S --lighting day|dawn_dusk|night|mixed\n"
    "               [--size WxH] [--lidar-range 40] [--val-fraction 0.2] [--supersample 2]\n"
    "       r4d-sim evaluate-ground DIR\n";

using tool::UsageError;

template <class T>
T parse_number(std::string_view flag, std::string_view text) {
    T value{};
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (ec != std::errc() || end != text.data() + text.size())
        throw UsageError{std::string(flag) + ": not a number: '" + std::string(text) + "'"};
    return value;
}

// The generate command's options, parsed and checked (nothing is written).
struct GenerateOptions {
    r4d::sim::WorldSettings cfg;
    std::string out;
    int frames = 0;
    std::uint64_t seed = 0;
    double val_fraction = 0.2;
    bool help = false;
};

GenerateOptions parse_generate(int argc, char** argv) {
    GenerateOptions o;
    std::optional<int> frames;
    std::optional<std::uint64_t> seed;
    bool lighting_given = false;
    for (int i = 1; i < argc; ++i) {
        const std::string_view flag = argv[i];
        if (flag == "--help" || flag == "-h") {
            o.help = true;
            return o;
        }
        if (i + 1 >= argc) throw UsageError{std::string(flag) + " needs a value (or is unknown)"};
        const std::string_view value = argv[++i];
        if (flag == "--out") o.out = std::string(value);
        else if (flag == "--frames") frames = parse_number<int>(flag, value);
        else if (flag == "--seed") seed = parse_number<std::uint64_t>(flag, value);
        else if (flag == "--lidar-range") o.cfg.lidar_range = parse_number<double>(flag, value);
        else if (flag == "--val-fraction") o.val_fraction = parse_number<double>(flag, value);
        else if (flag == "--supersample") o.cfg.supersample = parse_number<int>(flag, value);
        else if (flag == "--lighting") {
            try {
                o.cfg.lighting = r4d::sim::parse_lighting(value);
            } catch (const r4d::Error& e) {
                throw UsageError{e.what()};
            }
            lighting_given = true;
        } else if (flag == "--size") {
            const std::size_t x = value.find('x');
            if (x == std::string_view::npos) throw UsageError{"--size: expected WxH, got '" + std::string(value) + "'"};
            o.cfg.width = parse_number<int>(flag, value.substr(0, x));
            o.cfg.height = parse_number<int>(flag, value.substr(x + 1));
        } else
            throw UsageError{"unknown option " + std::string(flag)};
    }
    if (o.out.empty() || !frames || !seed || !lighting_given)
        throw UsageError{"--out, --frames, --seed and --lighting are required"};
    if (*frames <= 0) throw UsageError{"--frames must be positive"};
    if (!(o.val_fraction >= 0 && o.val_fraction <= 1)) throw UsageError{"--val-fraction must lie in [0, 1]"};
    try {
        o.cfg.validate();
    } catch (const r4d::Error& e) {
        throw UsageError{e.what()};
    }
    o.frames = *frames, o.seed = *seed;
    return o;
}

int generate(int argc, char** argv) {
    const GenerateOptions o = parse_generate(argc, argv);
    if (o.help) {
        std::cout << usage;
        return 0;
    }
    tool::require_output_folder(o.out);
    // On a terminal one line redrawn in place, in a log one line per tenth of the frames.
    const bool terminal = isatty(STDERR_FILENO);
    const int every = terminal ? 100 : std::max(1, o.frames / 10);
    r4d::sim::write_dataset(o.out, o.cfg, o.seed, o.frames, o.val_fraction, [&](int done) {
        if (done % every == 0 || done == o.frames)
            std::fprintf(stderr, terminal ? "\rr4d-sim: %d / %d frames" : "r4d-sim: %d / %d frames\n", done, o.frames);
    });
    if (terminal) std::fprintf(stderr, "\n");
    return 0;
}

int evaluate_ground(int argc, char** argv) {
    if (argc != 3) throw UsageError{"evaluate-ground takes one argument: the dataset folder"};
    const r4d::sim::GroundStudy s = r4d::sim::study_ground_line(argv[2]);
    std::printf("frames %d  targets %d  references/frame %.2f\n", s.frames, s.targets, s.references_per_frame);
    std::printf("Abs Rel, mean camera pitch and height: %.4f\n", s.abs_rel_prior);
    std::printf("Abs Rel, ground line fitted to references: %.4f\n", s.abs_rel_fitted);
    return 0;
}

}  // namespace

#ifndef R4D_TOOL_NO_MAIN  // fuzz/tool_args.cpp includes the tool for its parser
int main(int argc, char** argv) {
    return tool::run("r4d-sim", usage, [&] {
        if (argc >= 2 && std::string_view(argv[1]) == "evaluate-ground") return evaluate_ground(argc, argv);
        return generate(argc, argv);
    });
}
#endif
