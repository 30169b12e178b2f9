#pragma once
// r4d-reproduce's arguments: its subcommands and their flags (apps/common/args.hpp parses them; the
// fuzzer, fuzz/tool_args.cpp, parses with the same declarations).
#include <r4d/core/box_noise.hpp>

#include "common/args.hpp"

namespace reproduce {

constexpr const char* usage =
    "usage: r4d-reproduce demo [--out DIR] [--quick] [--resume] [--engine onednn|reference] [--precision fp32|bf16]\n"
    "       r4d-reproduce sim [--root DIR] --table main|sources|learning|embeddings|relative|refs|ood|sigma|camera|\n"
    "                         per-range|attention|dropout|uncertainty|all (or a comma-separated list) --out DIR\n"
    "                         [--scale quick|standard|full] [--reference-dropout P] [--box-noise F] [--resume]\n"
    "                         [--engine onednn|reference] [--precision fp32|bf16] [--seed S]\n"
    "         --scale: quick (CI), standard (the world of --root, 14 epochs), full (docs/results.md:\n"
    "                  its own world in DIR/world unless --root, longer schedules)\n"
    "         --table dropout: the reference dropout candidates (choose on a development world)\n"
    "         --table uncertainty: the uncertainty head's intervals per condition (and calibration.svg)\n"
    "         --reference-dropout P: drop each reference of a training batch with probability P\n"
    "                                (default: the scale's)\n"
    "         --resume: continue an interrupted run of the same command from its training states in\n"
    "                   DIR/state (finished models are not trained again); without it they are cleared\n"
    "         --engine (demo and sim): the CNN trunks' convolutions train and infer on oneDNN (the default\n"
    "                  where built in) or on r4d's own code (reference: the code of the tables before issue 34)\n"
    "         --precision bf16 (demo and sim; oneDNN, AVX512_BF16 or AMX): bf16 products, fp32 sums\n"
    "                  and weights (mixed precision)\n"
    "         --seed S (sim): the main table's models train with seed S (default 1; other tables fix theirs)\n"
    "       r4d-reproduce kitti --root DIR [--folds DIR | --train-split A --eval-split B] --out DIR [--quick]\n"
    "                           [--box-noise F] [--baseline-training long-range|all-distances]\n"
    "                           [--svr tuned|libsvm-defaults] [--methods SVR,DisNet,R4D-NA,R4D,R4D-Laplace]\n"
    "         --folds DIR: cross-validation over DIR/fold_0.txt, fold_1.txt, ... (default tools/kitti_splits,\n"
    "                      the drive-disjoint folds of r4d-kitti splits): mean +- sd over the folds\n"
    "         --train-split A --eval-split B: one run instead (e.g. train -> val, the paper's protocol)\n"
    "         --box-noise F (sim and kitti): detector-like jitter of every box edge, F x the box side\n"
    "                                       (0 = exact labels)\n";

inline const tool::args::Spec& arguments() {
    using namespace tool::args;
    const auto out = [](bool needed) {
        const Flag f = path("--out", "DIR", "where results.json, results.md and the figures go");
        return needed ? required(f) : f;
    };
    const Flag quick = on("--quick", "the same as --scale quick (CI)");
    const Flag resume = on("--resume", "continue an interrupted run from its training states in DIR/state");
    const Flag scale = choice("--scale", {"quick", "standard", "full"});
    const Flag dropout = open_above(number("--reference-dropout", "P", 0, 1,
                                           "drop each reference of a training batch with probability P"));
    const Flag precision = choice("--precision", {"fp32", "bf16"}, "the CNN trunks' training: bf16 products on oneDNN (mixed precision)");
    const Flag engine = choice("--engine", {"onednn", "reference"}, "the CNN trunks' code: oneDNN (default where built in) or r4d's own");
    const Flag box_noise = number("--box-noise", "F", 0, r4d::box_noise_max_fraction,
                                  "detector-like jitter of every box edge, F x the box side (0 = exact labels)");
    static const Spec spec{
        "r4d-reproduce",
        usage,
        {{"demo", {out(false), quick, resume, scale, dropout, precision, engine}, {}, "DisNet, Zhu & Fang and R4D on a small world"},
         {"sim",
          {path("--root", "DIR", "the world (default with --scale full: its own, in DIR/world)"),
           required(list("--table", "NAME[,NAME...]",
                         {"main", "sources", "learning", "embeddings", "relative", "refs", "ood", "sigma", "camera",
                          "per-range", "attention", "dropout", "uncertainty", "temporal", "all"})),
           out(true), scale, dropout, box_noise, quick, resume, precision, engine,
           integer("--drive-seed", "S", 0, 9e15, "the seed of the temporal table's drives (2040)"),
           integer("--seed", "S", 1, 1e9, "the main table's training seed (1): initialisation, batch order, augmentation")},
          {},
          "the paper's tables on the synthetic world"},
         {"kitti",
          {required(path("--root", "DIR", "KITTI root with label_2/, calib/ and ImageSets/")),
           path("--folds", "DIR", "cross-validation over DIR/fold_K.txt (default tools/kitti_splits)"),
           text("--train-split", "A", "one run instead: train on A ..."), text("--eval-split", "B", "... evaluate on B"),
           out(true), quick, scale, box_noise, choice("--baseline-training", {"long-range", "all-distances"}),
           choice("--svr", {"tuned", "libsvm-defaults"}), list("--methods", "SVR,DisNet,R4D-NA,R4D,R4D-Laplace")},
          {},
          "the geometry-only comparison on real KITTI labels"}}};
    return spec;
}

}  // namespace reproduce
