#!/usr/bin/python3
"""A trunk's training step, r4d's bench_cnn TrainStep next to torchvision's (issue 34, item 1).

    R4D_BUILD_DIR=build/release /usr/bin/python3 bench/compare_train.py [--quick] [--clock wall|cpu] [--no-docs]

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
import os
import subprocess
import sys

import torch
import torch.nn as nn
import torchvision

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compare_backbone import bench_cnn_args, r4d_run, sgemm_peaks  # noqa: E402
from compare_torch import (best_torch_ms, clock_of, r4d_threads_note, run_description,  # noqa: E402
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


def main():
    args, bench, min_time, blas, load0 = bench_cnn_args(__doc__)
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
