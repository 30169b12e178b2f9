#!/usr/bin/python3
"""Training steps side by side with PyTorch (issue 34, item 1): a trunk's, and image R4D's whole step.

    R4D_BUILD_DIR=build/release /usr/bin/python3 bench/compare_train.py [--quick] [--clock wall|cpu] [--no-docs]
    R4D_BUILD_DIR=build/release /usr/bin/python3 bench/compare_train.py --recipe [...]

--recipe: the whole training step of image R4D at the world recipe's batch and image size, r4d's
bench_head RecipeStep next to tools/torch/r4d_mirror.py (the same composition, parameter for
parameter: the script checks the signatures agree), and its parts, each timed alone: the trunk's
forward (training mode), its forward and backward (the backward: their difference), the head on a
fixed map of the trunk's output (graph, ROIAlign, the ROI FCs, fusion, heads, losses and their
backward, down to the map's gradient) and the optimiser (clip_grad_norm + AdamW).
The mirror runs as a PyTorch user writes it (fp32 eager, or its trunk under bf16 autocast), at
the thread settings below, fastest kept; r4d on its own convolutions, oneDNN's in fp32, and in
bf16. Writes the "train-step" section of docs/performance.md.

Without --recipe:
The step is bench_cnn's: ResNet-18 or -50 to layer3 at width 1, BatchNorm in training mode, a batch
of 2 x 3 x 128 x 416, forward and backward (input and weight gradients) with a constant output
gradient; no optimiser step (it is a few ms of element-wise work); one step before the timing
(first touch, oneDNN's primitives made). r4d runs its convolutions on its own code and, where
built in, on oneDNN's primitives (Conv2d::set_engine), in fp32 and, where the CPU has bf16
products, in bf16 (fp32 sums, gradients and weights). Torch 1.13 runs it in fp32
eager and in bf16 autocast (torch.autocast("cpu", torch.bfloat16): bf16 convolutions through
oneDNN, fp32 weights), each at the thread settings of compare_torch.py, fastest kept. Prints
    TORCH <depth> <threads> <precision> <ms>   R4D <depth> <threads> <own|oneDNN|bf16> <ms>
    RATIO <depth> <threads> <torch fp32 / r4d's best fp32>
and writes the table, with bench_cnn's SGEMM peak and each side's GFLOP/s over the step's
3 x forward GEMM flops (bench_cnn's count), into the "train" section of docs/performance.md.
The 2-thread rows need a build with -DR4D_OPENMP=ON (otherwise n/a).
"""
import contextlib
import os
import subprocess
import sys

import numpy as np
import torch
import torch.nn as nn
import torchvision

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compare_backbone import bench_cnn_args, r4d_run, sgemm_peaks  # noqa: E402
from compare_torch import (m, best_torch_ms, clock_of, r4d_figures, r4d_threads_note, run_description,  # noqa: E402
                           setting_name, torch_header, write_section)

BATCH, H, W = 2, 128, 416


def trunk(depth):
    m = getattr(torchvision.models, f"resnet{depth}")(weights=None)
    return nn.Sequential(m.conv1, m.bn1, m.relu, m.maxpool, m.layer1, m.layer2, m.layer3).train()


def torch_step(depth, precision):
    """One training step as a no-argument call."""
    model = trunk(depth)
    x = torch.rand(BATCH, 3, H, W)

    def run():
        model.zero_grad(set_to_none=True)
        if precision == "bf16":
            with torch.autocast("cpu", dtype=torch.bfloat16):
                y = model(x)
        else:
            y = model(x)
        y.backward(torch.full_like(y, 1e-3))
    return run


# ---- image R4D's whole step (--recipe) ------------------------------------------------------------
RECIPE = m.Config(depth=18, width=0.125, last_stage=2, node_dim=64, edges=("shared", ("union", 64, 7), ("geo", 64)),
                  fusion=("attention", 2, 64), absolute_hidden=128, relative_hidden=128)
RECIPE_BATCH, RECIPE_W, RECIPE_H, RECIPE_TARGETS, RECIPE_REFS = 8, 320, 96, 6, 8  # bench/head.cpp's kRecipe*
PARTS = ("step", "trunk forward", "trunk backward", "head", "optimiser")


def recipe_frames(seed=4):
    """bench_head's recipe_batch in shape: 8 frames of 320 x 96, 6 targets and 8 references each,
    boxes 4-60 px wide (the times depend on the counts, not on where the boxes are)."""
    rng = np.random.default_rng(seed)

    def box():
        w = float(rng.uniform(4, 60))
        h = w * float(rng.uniform(0.5, 0.9))
        x, y = float(rng.uniform(0, RECIPE_W - w)), float(rng.uniform(20, RECIPE_H - h))
        return (x, y, x + w, y + h)
    return [m.Frame(RECIPE_W, RECIPE_H, rng.random((RECIPE_H, RECIPE_W, 3), dtype=np.float32),
                    [(box(), float(rng.uniform(40, 150))) for _ in range(RECIPE_TARGETS)],
                    [(box(), float(rng.uniform(5, 40)), "lidar", 1.0) for _ in range(RECIPE_REFS)], f"recipe-{i}")
            for i in range(RECIPE_BATCH)]


def mirror_parts(precision):
    """The mirror's step and its parts as no-argument calls (the trainer's: zero_grad, the loss,
    backward, clip_grad_norm 10, AdamW at the recipe's 2e-3)."""
    torch.manual_seed(1)
    model = m.Estimator(RECIPE).train()
    frames = recipe_frames()
    images = model.images(frames)
    opt = torch.optim.AdamW(model.parameters(), lr=2e-3, weight_decay=1e-4)
    cast = (lambda: torch.autocast("cpu", dtype=torch.bfloat16)) if precision == "bf16" else contextlib.nullcontext

    def optimise():
        nn.utils.clip_grad_norm_(model.parameters(), 10.0)
        opt.step()

    def step():
        opt.zero_grad(set_to_none=True)
        if precision == "bf16":  # torch 1.13's CPU autocast fails on the head's LayerNorms (bf16 input, fp32 weight):
            with cast():         # the trunk alone, as r4d's bf16 training (its convolutions' products)
                features = model.backbone(model.images(frames)).float()
            loss = m.loss_of(model, frames, features=features)
        else:
            loss = m.loss_of(model, frames)
        loss.backward()
        optimise()

    def trunk_forward():
        with cast():
            model.backbone(images)

    def trunk_step():
        with cast():
            y = model.backbone(images)
        y.backward(torch.full_like(y, 1e-3))
    features = model.backbone(images).detach()

    def head():  # on a fixed map, its gradient computed (the trunk would need it)
        opt.zero_grad(set_to_none=True)
        m.loss_of(model, frames, features=features.clone().requires_grad_()).backward()
    step()  # every parameter has a gradient: the optimiser part alone can run
    return {"step": step, "trunk forward": trunk_forward, "trunk fb": trunk_step, "head": head, "optimiser": optimise}


def split(t):
    """{step, trunk forward, trunk fb, head, optimiser} ms -> the PARTS (the trunk's backward by difference)."""
    return {"step": t["step"], "trunk forward": t["trunk forward"], "trunk backward": t["trunk fb"] - t["trunk forward"],
            "head": t["head"], "optimiser": t["optimiser"]}


def recipe_main(args, bench_cnn, min_time, blas, load0):
    bench = os.path.join(os.path.dirname(bench_cnn), "bench_head")
    label = r4d_run(bench, "RecipeStep/part:0/mode:0$", 1, 0.01).get("label", "")
    if label != RECIPE.signature():
        sys.exit(f"bench_head's RecipeStep is {label!r}, the mirror's composition {RECIPE.signature()!r}")
    machine, rows, wins = [], [], {}
    steps = {p: mirror_parts(p) for p in ("fp32", "bf16")}
    for threads in args.threads:
        clock = clock_of(args, threads)
        r = r4d_figures(bench, threads, "^(Machine(_SgemmPeak|/GemmOnednn)|RecipeStep/)", min_time)
        used = int(r["Machine_SgemmPeak"].get("threads", 1))
        flops = r["RecipeStep/part:1/mode:0"]["forward_GFLOP"]  # the trunk's forward, in every mode
        rate = lambda b: b["GFLOPs"] * b["cpu"] / b[clock]  # the counters are rates per CPU second
        peak = {"fp32": rate(r["Machine_SgemmPeak"]), "bf16": None}
        for p, key in (("fp32", "Machine/GemmOnednn/bf16:0"), ("bf16", "Machine/GemmOnednn/bf16:1")):
            if "GFLOPs" in r.get(key, {}):  # the higher of Eigen's and oneDNN's: the GEMM peak
                peak[p] = max(peak[p] or 0, rate(r[key]))
        machine.append(f"- R4D_THREADS={threads}: GEMM 2048^3 peak fp32 {peak['fp32']:.0f}"
                       + (f", bf16 {peak['bf16']:.0f}" if peak["bf16"] else "") + f" GFLOP/s; r4d ran {used} thread(s)")
        print("MACHINE " + machine[-1][2:], flush=True)
        sides = {}
        for p, calls in steps.items():
            t = {}
            for name, fn in calls.items():
                t[name], s = best_torch_ms(fn, threads, blas, args.repeats, clock, reduce=min, warm=2)
                if name == "step":
                    wins.setdefault(threads, {}).setdefault(s, 0)
                    wins[threads][s] += 1
                    setting = s
            sides[f"torch {p} " + ("eager" if p == "fp32" else "autocast (trunk)")] = (p, split(t), setting_name(setting))
        if used == threads:
            for mode, name in ((0, "r4d fp32, own"), (1, "r4d fp32, oneDNN"), (2, "r4d bf16")):
                t = {key: r[f"RecipeStep/part:{part}/mode:{mode if part != 4 else 0}"] for part, key in
                     ((0, "step"), (1, "trunk forward"), (2, "trunk fb"), (3, "optimiser"), (4, "head"))}
                if any("error_message" in b for b in t.values()):
                    continue  # no oneDNN in the build, or no bf16 in the CPU
                sides[name] = ("bf16" if mode == 2 else "fp32", split({k: b[clock] for k, b in t.items()}), "")
        else:
            print(f"R4D {threads} {r4d_threads_note(bench, threads, used)}", flush=True)
        best = {p: min((v[1]["step"] for k, v in sides.items() if k.startswith("r4d") and v[0] == p), default=None)
                for p in ("fp32", "bf16")}
        for name, (p, t, setting) in sides.items():
            print(f"{name.split()[0].upper()} {threads} {name}: " + " ".join(f"{k}={v:.1f}" for k, v in t.items()), flush=True)
            share = f"{2 * flops / (t['trunk backward'] / 1e3) / peak[p]:.2f}" if peak[p] and t["trunk backward"] > 0 else "n/a"
            vs = f"{t['step'] / best[p]:.2f}" if name.startswith("torch") and best[p] else ""
            if vs:
                print(f"RATIO {threads} {name} {vs}", flush=True)
            rows.append(f"| {threads} | {name} | " + " | ".join(f"{t[k]:.1f}" for k in PARTS) + f" | {share} | {setting} | {vs} |")
    if not args.no_docs:
        write_section(args.docs, "train-step", "bench/compare_train.py --recipe",
                      [f"Image R4D's whole training step at the world recipe's size ({RECIPE_BATCH} frames of "
                       f"{RECIPE_W} x {RECIPE_H}, {RECIPE_TARGETS} targets and {RECIPE_REFS} references each; "
                       f"`{RECIPE.signature()}`; the trunk's forward: {flops:.3f} GFLOP), ms:", ""]
                      + machine + [torch_header(blas, wins), run_description(args, load0), "",
                                   "| threads | side | step | trunk forward | trunk backward | head (graph, ROIAlign, FCs, "
                                   "fusion, heads, losses: forward and backward) | optimiser | trunk backward GFLOP/s "
                                   "over the GEMM peak of its precision | torch setting | torch / r4d's best of the same "
                                   "precision (the step) |",
                                   "|---|---|---|---|---|---|---|---|---|---|"] + rows)


def main():
    args, bench, min_time, blas, load0 = bench_cnn_args(__doc__, lambda ap: ap.add_argument(
        "--recipe", action="store_true", help="image R4D's whole step at the world recipe's size"))
    if args.recipe:
        return recipe_main(args, bench, min_time, blas, load0)
    machine, used, peak = sgemm_peaks(args, bench, min_time)
    rows, wins = [], {}
    for depth in args.depths:
        steps = {p: torch_step(depth, p) for p in ("fp32", "bf16")}
        for threads in args.threads:
            clock = clock_of(args, threads)
            times = {}
            for p, fn in steps.items():
                ms, s = best_torch_ms(fn, threads, blas, args.repeats, clock, reduce=min, warm=2)
                times[p] = (ms, s)
                wins.setdefault(threads, {}).setdefault(s, 0)
                wins[threads][s] += 1
                print(f"TORCH {depth} {threads} {p} {ms:.1f}", flush=True)
            torch_cells = f"{times['fp32'][0]:.0f} | {times['bf16'][0]:.0f} | {setting_name(times['fp32'][1])}"
            if used[threads] != threads:
                print(f"R4D {depth} {threads} {r4d_threads_note(bench, threads, used[threads])}", flush=True)
                rows.append(f"| ResNet-{depth} | {threads} | n/a | n/a | n/a | {torch_cells} | n/a | n/a | n/a | n/a |")
                continue
            r4d = {}
            for engine, label in ((0, "own"), (1, "oneDNN"), (2, "bf16")):
                try:
                    r = r4d_run(bench, f"TrainStep<{depth}>/width_pct:100/engine:{engine}$", threads, min_time)
                except (subprocess.CalledProcessError, KeyError, IndexError, ValueError):
                    continue  # a build without oneDNN skips engine 1
                if "error_message" in r:
                    continue
                r4d[label] = (r[clock], r["GFLOPs"] * r["cpu"] / 1e3)  # ms, GFLOP per step (counter per CPU second)
                print(f"R4D {depth} {threads} {label} {r4d[label][0]:.1f}", flush=True)
            best = min(v for k, v in r4d.items() if k != "bf16")  # the fastest exact (fp32) path
            flops = best[1]
            ratio = times["fp32"][0] / best[0]
            print(f"RATIO {depth} {threads} {ratio:.3f}", flush=True)
            share = lambda t: flops / (t / 1e3) / peak[threads]  # of the SGEMM peak
            cell = lambda k: f"{r4d[k][0]:.0f}" if k in r4d else "n/a"
            bf16_ratio = f"{times['bf16'][0] / r4d['bf16'][0]:.2f}" if "bf16" in r4d else "n/a"
            rows.append(f"| ResNet-{depth} | {threads} | {cell('own')} | {cell('oneDNN')} | {cell('bf16')} | {torch_cells} | "
                        f"{ratio:.2f} | {bf16_ratio} | {share(best[0]):.2f} | {share(times['fp32'][0]):.2f} |")
    if not args.no_docs:
        write_section(args.docs, "train", "bench/compare_train.py",
                      [f"A trunk's training step against torchvision (PyTorch 1.13), to layer3, width 1, "
                       f"{BATCH}x3x{H}x{W}, BatchNorm training, forward + backward:", ""]
                      + machine + [torch_header(blas, wins), run_description(args, load0), "",
                                   "| trunk | threads | r4d fp32, own ms | r4d fp32, oneDNN convolutions ms | r4d bf16 ms "
                                   "| torch fp32 ms | torch bf16 autocast ms | torch setting (fp32) "
                                   "| torch fp32 / r4d's best fp32 | torch bf16 / r4d bf16 "
                                   "| r4d's best fp32 GFLOP/s over the SGEMM peak | torch fp32 GFLOP/s over the SGEMM peak |",
                                   "|---|---|---|---|---|---|---|---|---|---|---|---|"] + rows)


if __name__ == "__main__":
    main()
