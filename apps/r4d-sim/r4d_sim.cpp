// r4d-sim: writes the synthetic long-range world as a KITTI object-format dataset (single frames)
// or tracking-format dataset (drives), and runs the ground-line study on one (see docs/sim.md).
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
    int frames = 0, sequences = 0;  // one of them
    r4d::sim::SequenceSettings timing;
    std::uint64_t seed = 0;
    double val_fraction = 0.2;
};

GenerateOptions generate_options(const tool::args::Parsed& a) {
    GenerateOptions o;
    o.out = a.get("--out");
    o.frames = a.integer<int>("--frames", 0);
    o.sequences = a.integer<int>("--sequences", 0);
    if ((o.frames > 0) == (o.sequences > 0)) throw a.error("give --frames N (single frames) or --sequences N (drives)");
    if (o.frames > 0 && (a.has("--length") || a.has("--rate"))) throw a.error("--length and --rate belong to --sequences");
    o.timing.length = a.number("--length", o.timing.length);
    o.timing.rate = a.number("--rate", o.timing.rate);
    o.seed = a.integer<std::uint64_t>("--seed", 0);
    o.cfg.lighting = r4d::sim::parse_lighting(a.get("--lighting"));
    if (const auto size = a.size("--size")) o.cfg.width = size->first, o.cfg.height = size->second;
    o.cfg.lidar_range = a.number("--lidar-range", o.cfg.lidar_range);
    o.val_fraction = a.number("--val-fraction", o.val_fraction);
    o.cfg.supersample = a.integer<int>("--supersample", o.cfg.supersample);
    try {
        o.cfg.validate();
        if (o.sequences > 0) o.timing.validate();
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
    const int total = o.frames > 0 ? o.frames : o.sequences;
    const char* unit = o.frames > 0 ? "frames" : "drives";
    const int every = terminal ? (o.frames > 0 ? 100 : 1) : std::max(1, total / 10);
    const auto progress = [&](int done) {
        if (done % every == 0 || done == total)
            std::fprintf(stderr, terminal ? "\rr4d-sim: %d / %d %s" : "r4d-sim: %d / %d %s\n", done, total, unit);
    };
    if (o.frames > 0) {
        r4d::sim::write_dataset(o.out, o.cfg, o.seed, o.frames, o.val_fraction, progress);
        if (terminal) std::fprintf(stderr, "\n");
        return 0;
    }
    const auto stats = r4d::sim::write_sequences(o.out, o.cfg, o.timing, o.seed, o.sequences, o.val_fraction, progress);
    if (terminal) std::fprintf(stderr, "\n");
    std::printf("%ld frames, %ld tracks, %ld labels; %ld beyond the LiDAR range (%g m), %.1f %% of them on a track "
                "LiDAR measured in an earlier frame\n",
                stats.frames, stats.tracks, stats.labels, stats.far_labels, o.cfg.lidar_range,
                100 * stats.far_measured_share());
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
