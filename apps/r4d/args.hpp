#pragma once
// The r4d command's arguments: its subcommands and their flags (apps/common/args.hpp parses them;
// the fuzzer, fuzz/tool_args.cpp, parses with the same declarations).
#include "common/args.hpp"

namespace r4d_cli {

constexpr const char* usage =
    "usage: r4d models\n"
    "       r4d train --root DIR --split S [--val-split S] --model NAME --out FILE\n"
    "                 [--epochs N] [--sigma METRES] [--seed N] [--cutoff METRES] [--radar] [--map] [--resume]\n"
    "                 [--calibration-split S] [--estimates N] [--engine onednn|reference] [--precision fp32|bf16]\n"
    "       r4d predict --model FILE|NAME --root DIR --split S --out DIR [--draw DIR] [--targets DIR]\n"
    "                   [--no-sample-check] [--engine onednn|reference] [--precision fp32|bf16]\n"
    "       r4d evaluate --model FILE|NAME --root DIR --split S [--out DIR] [--targets DIR] [--no-sample-check]\n"
    "                    [--engine onednn|reference] [--precision fp32|bf16]\n"
    "\n"
    "  models    the compositions train knows, what each needs, and the bundled trained models\n"
    "  train     trains NAME with its recipe (models/recipes.hpp) on the split's pseudo long-range targets and\n"
    "            writes FILE (safetensors); the training state is written after every epoch to\n"
    "            FILE.state, and --resume continues an interrupted run from it (without --resume an\n"
    "            old state is discarded); --val-split reports validation metrics after every epoch;\n"
    "            --calibration-split (models with an uncertainty head, *-laplace): after training, scales\n"
    "            the spread by a factor and a power of the distance so that 90 % intervals cover 90 %\n"
    "            of that split's targets (drives the model did not train on, and not those you report)\n"
    "            --estimates (geometry-temporal): per track, the model's own earlier estimates it takes as\n"
    "            references besides the track's LiDAR measurements (8; 0: measured only); with N > 0 it trains\n"
    "            on the drives as streamed by two models of the other half of the drives (3 trainings)\n"
    "            --engine (image models): the trunk's convolutions train on oneDNN (the default where\n"
    "            built in) or on r4d's own code (reference); both fp32, equal to float rounding;\n"
    "            --precision bf16 (image models, oneDNN, AVX512_BF16 or AMX): bf16 products, fp32 sums and weights\n"
    "  predict   writes DIR/<id>.txt (KITTI label lines of the targets, the predicted distance as the\n"
    "            location's z) and DIR/<id>.json (references used, fusion weights; with an uncertainty\n"
    "            head the spread and the 80 % and 90 % intervals) per frame, and with ground truth\n"
    "            DIR/metrics.json, metrics.md and evaluate's charts; --draw writes a picture per frame; on a tracking root\n"
    "            DIR/<seq>.txt (label_02 lines of the targets) and DIR/<seq>/<frame>.json, each sequence\n"
    "            streamed frame by frame (a temporal model with its own earlier estimates)\n"
    "  evaluate  prints the seven metrics and per-range bins (with an uncertainty head also the\n"
    "            intervals' coverage and width); --out writes metrics.json and metrics.md, and the pictures\n"
    "            scatter.svg|png (predicted against true distance) and per_range.svg|png (Abs Rel by distance)\n"
    "  --no-sample-check  loads the model without re-running its parity sample (a check that the\n"
    "            file's weights compute what they computed when saved; it costs one small prediction)\n"
    "  --engine  (predict, evaluate) the trunk of an image model infers on oneDNN (the default where built\n"
    "            in; BatchNorm folded) or on r4d's own code (reference); both fp32, equal to float rounding\n"
    "  --precision  bf16: the model's trunk and ROI FCs run in bf16 (oneDNN; AVX512_BF16 or AMX), where\n"
    "            this build and CPU can (else a note, and fp32); fp32 (default)\n"
    "  --model   a file, or the name of a bundled model (r4d models lists them)\n"
    "  --root    a KITTI object-format folder (label_2/), or a tracking one (label_02/, calib/, oxts/,\n"
    "            lidar/; the geometry models; geometry-temporal reads only these): docs/data.md\n"
    "  --cutoff  the pseudo long-range rule: targets at z >= METRES, LiDAR references nearer (40)\n"
    "  --targets a detector's boxes as the targets: DIR/<id>.txt in KITTI format; those of Car, Van, Truck\n"
    "            that no reference covers (IoU >= 0.5); ground truth from the label target each overlaps\n";

inline const tool::args::Spec& arguments() {
    using namespace tool::args;
    const Flag root = required(path("--root", "DIR", "a KITTI object-format or tracking folder"));
    const Flag split = required(text("--split", "S", "an image set (object root) or sequence list (tracking root): DIR/ImageSets/S.txt"));
    const Flag model = required(text("--model", "FILE|NAME", "a file, or the name of a bundled model (r4d models)"));
    const Flag targets = path("--targets", "DIR", "a detector's boxes as the targets: DIR/<id>.txt (KITTI format)");
    const Flag no_check = on("--no-sample-check", "load the model without re-running its parity sample");
    const Flag precision = choice("--precision", {"fp32", "bf16"}, "bf16: the trunk and ROI FCs in bf16 where they can");
    const Flag engine = choice("--engine", {"onednn", "reference"}, "an image model's trunk infers on oneDNN (default where built in) or r4d's own code");
    static const Spec spec{
        "r4d",
        usage,
        {{"models", {}, {}, "the compositions train knows, what each needs, and the bundled trained models"},
         {"train",
          {root, split, text("--val-split", "S", "validation metrics after every epoch"),
           required(text("--model", "NAME", "the composition (r4d models lists them)")),
           required(path("--out", "FILE", "the model file (safetensors); its training state goes to FILE.state")),
           integer("--epochs", "N", 1, 100000), number("--sigma", "METRES", 0, 10000, "distance augmentation (0: none)"),
           integer("--seed", "N", 0, 1e9),
           number("--cutoff", "METRES", 1, 1000, "targets at z >= METRES, LiDAR references nearer (default 40)"),
           on("--radar", "references from radar/"), on("--map", "references from map/"),
           on("--resume", "continue from FILE.state"),
           text("--calibration-split", "S", "calibrate the uncertainty head's spread on S (*-laplace models)"),
           integer("--estimates", "N", 0, 100, "geometry-temporal: own earlier estimates per track as references (8)"),
           choice("--engine", {"onednn", "reference"}, "image models: the trunk trains (and validates) on oneDNN (default where built in) or r4d's own code"),
           choice("--precision", {"fp32", "bf16"}, "image models: the trunk's convolutions multiply in bf16 (oneDNN; mixed precision)")},
          {},
          "trains NAME with its recipe on the split's pseudo long-range targets and writes FILE"},
         {"predict",
          {model, root, split, required(path("--out", "DIR", "per frame DIR/<id>.txt and DIR/<id>.json")),
           path("--draw", "DIR", "a picture per frame: targets, references, fusion weights"), targets, no_check, engine, precision},
          {},
          "predicts the distance of every target"},
         {"evaluate",
          {model, root, split, path("--out", "DIR", "writes metrics.json, metrics.md and the scatter and per-range charts"), targets, no_check, engine, precision},
          {},
          "prints the seven metrics and per-range bins"}}};
    return spec;
}

}  // namespace r4d_cli
