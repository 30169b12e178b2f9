// r4d-sim: writes the synthetic long-range world as a KITTI object-format dataset, and runs the
// ground-line study on one (see docs/sim.md).
#include <r4d/sim/dataset.hpp>
#include <r4d/sim/ground.hpp>

#include "args.hpp"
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


// The generate command's options, checked (nothing is written).
struct GenerateOptions {
    r4d::sim::WorldSettings cfg;
    std::string out;
    int frames = 0;
    std::uint64_t seed = 0;
    double val_fraction = 0.2;
};

GenerateOptions generate_options(const tool::args::Parsed& a) {
    GenerateOptions o;
    o.out = a.get("--out");
    o.frames = a.integer<int>("--frames", 0);
    o.seed = a.integer<std::uint64_t>("--seed", 0);
    o.cfg.lighting = r4d::sim::parse_lighting(a.get("--lighting"));
    if (const auto size = a.size("--size")) o.cfg.width = size->first, o.cfg.height = size->second;
    o.cfg.lidar_range = a.number("--lidar-range", o.cfg.lidar_range);
    o.val_fraction = a.number("--val-fraction", o.val_fraction);
    o.cfg.supersample = a.integer<int>("--supersample", o.cfg.supersample);
    try {
        o.cfg.validate();
    } catch (const r4d::Error& e) {
        throw a.error(e.what());
    }
    return o;
}

int generate(const tool::args::Parsed& a) {
    const GenerateOptions o = generate_options(a);
    tool::require_output_folder(o.out, "--out", a.help);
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

int evaluate_ground(const tool::args::Parsed& a) {
    const r4d::sim::GroundStudy s = r4d::sim::study_ground_line(a.positionals.at(0));
    std::printf("frames %d  targets %d  references/frame %.2f\n", s.frames, s.targets, s.references_per_frame);
    std::printf("Abs Rel, mean camera pitch and height: %.4f\n", s.abs_rel_prior);
    std::printf("Abs Rel, ground line fitted to references: %.4f\n", s.abs_rel_fitted);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    return tool::run("r4d-sim", [&] {
        const tool::args::Parsed a = tool::args::parse(r4d_sim::arguments(), argc, argv);
        if (a.reply) {
            std::cout << *a.reply;
            return 0;
        }
        if (a.command == "evaluate-ground") return evaluate_ground(a);
        return generate(a);
    });
}
