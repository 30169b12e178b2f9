#!/usr/bin/python3
"""torchvision ResNet-18/50 trunks (to layer3) at KITTI size next to r4d's bench_cnn.

    R4D_BUILD_DIR=build/omp /usr/bin/python3 bench/compare_backbone.py [--quick] [--clock wall|cpu] [--no-docs]

Runs bench_cnn's Trunk benchmarks (R4D_BUILD_DIR/bench/bench_cnn, or --bench) with R4D_THREADS=1
and 2; the 2-thread rows need a build configured with -DR4D_OPENMP=ON, otherwise they print n/a.
Torch 1.13 (oneDNN convolutions) runs in eval mode, the fastest of eager,
torch.jit.freeze(torch.jit.trace(model)) and torch.jit.freeze(torch.jit.script(model)), each at the
thread settings of compare_torch.py (torch.set_num_threads x the BLAS pool). Prints
    TORCH <name> <threads> <ms>   SETTING <name> <threads> <variant> torch=<n> blas=<n>
    R4D <name> <threads> <ms>     RATIO <name> <threads> <torch/r4d>
(RATIO > 1: r4d is faster) and writes the table, with bench_cnn's SGEMM peak from the same run,
into the "backbone" section of docs/performance.md. Times per image: torch the best of the
repeats, r4d Google Benchmark's mean; wall time by default, with --clock cpu CPU time for the
1-thread rows (see compare_torch.py).
"""
import argparse
import json
import os
import subprocess
import sys

import torch
import torch.nn as nn
import torchvision

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compare_torch import (ROOT, best_torch_ms, clock_of, r4d_threads_note, run_description,  # noqa: E402
                           setting_name, torch_on_openblas, torch_header, warn_if_netlib, write_section)

H, W = 384, 1248


def trunk(depth):
    m = getattr(torchvision.models, f"resnet{depth}")(weights=None)
    return nn.Sequential(m.conv1, m.bn1, m.relu, m.maxpool, m.layer1, m.layer2, m.layer3).eval()


def torch_variants(depth):
    """Eager and the two frozen TorchScript forms of the trunk, each as a no-argument call."""
    x = torch.rand(1, 3, H, W)
    model = trunk(depth)
    with torch.no_grad():
        variants = {"eager": model, "trace+freeze": torch.jit.freeze(torch.jit.trace(model, x)),
                    "script+freeze": torch.jit.freeze(torch.jit.script(model))}

    def call(v):
        def run():
            with torch.no_grad():
                v(x)
        return run
    return {name: call(v) for name, v in variants.items()}


def torch_ms(variants, threads, blas, repeats, clock):
    """Fastest (ms, variant, setting); two warm-up calls each (oneDNN's fusion passes)."""
    best = None
    for name, fn in variants.items():
        ms, s = best_torch_ms(fn, threads, blas, repeats, clock, reduce=min, warm=2)
        if best is None or ms < best[0]:
            best = (ms, name, s)
    return best


def r4d_run(bench, pattern, threads, min_time):
    env = dict(os.environ, R4D_THREADS=str(threads))
    out = subprocess.run([bench, f"--benchmark_filter={pattern}", "--benchmark_format=json",
                          f"--benchmark_min_time={min_time}"], env=env, capture_output=True, text=True,
                         check=True).stdout
    b = json.loads(out)["benchmarks"][0]
    scale = {"ms": 1.0, "us": 1e-3, "ns": 1e-6, "s": 1e3}[b["time_unit"]]
    return dict(b, wall=b["real_time"] * scale, cpu=b["cpu_time"] * scale)


def bench_cnn_args(doc, extra=None):
    """The command line shared with compare_train.py (extra(parser) adds its own options); returns
    (args, bench binary, min_time, blas, load0)."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    if extra:
        extra(ap)
    ap.add_argument("--bench", help="path of the bench_cnn binary (default: $R4D_BUILD_DIR/bench/bench_cnn)")
    ap.add_argument("--repeats", type=int, default=None,
                    help="torch repeats per variant and setting (default 3, --quick 1)")
    ap.add_argument("--quick", action="store_true", help="fewer repeats (a trial run)")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    ap.add_argument("--depths", type=int, nargs="+", default=[18, 50])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--docs", default=os.path.join(ROOT, "docs", "performance.md"))
    ap.add_argument("--no-docs", action="store_true")
    args = ap.parse_args()
    args.repeats = args.repeats or (1 if args.quick else 3)
    load0 = os.getloadavg()[0]
    bench = args.bench or os.path.join(os.environ.get("R4D_BUILD_DIR", os.path.join(ROOT, "build", "release")),
                                       "bench", "bench_cnn")
    blas = torch_on_openblas()
    warn_if_netlib(blas)
    return args, bench, 0.3 if args.quick else 1.0, blas, load0


def sgemm_peaks(args, bench, min_time):
    """bench_cnn's SGEMM peak per thread count: (docs lines, threads r4d ran, GFLOP/s)."""
    machine, used, peak = [], {}, {}
    for threads in args.threads:
        b = r4d_run(bench, "SgemmPeak/2048", threads, min_time)
        used[threads] = int(b["threads"])
        peak[threads] = b["GFLOPs"] * b["cpu"] / b[clock_of(args, threads)]  # the counter is a rate per CPU second
        machine.append(f"- R4D_THREADS={threads}: SGEMM 2048 (Eigen, bench_cnn) {peak[threads]:.0f} GFLOP/s; "
                       f"r4d ran {used[threads]} thread(s)")
        print("MACHINE " + machine[-1][2:], flush=True)
    return machine, used, peak


def main():
    args, bench, min_time, blas, load0 = bench_cnn_args(__doc__)
    machine, used, _ = sgemm_peaks(args, bench, min_time)
    rows, wins = [], {}
    for depth in args.depths:
        name = f"resnet{depth}_layer3"
        variants = torch_variants(depth)
        for threads in args.threads:
            clock = clock_of(args, threads)
            t, variant, s = torch_ms(variants, threads, blas, args.repeats, clock)
            wins.setdefault(threads, {}).setdefault(s, 0)
            wins[threads][s] += 1
            how = f"{variant} {setting_name(s)}"
            print(f"TORCH {name} {threads} {t:.1f}\nSETTING {name} {threads} {how}", flush=True)
            if used[threads] != threads:
                print(f"R4D {name} {threads} {r4d_threads_note(bench, threads, used[threads])}", flush=True)
                rows.append(f"| ResNet-{depth} | {threads} | n/a | {t:.0f} | {how} | n/a |")
                continue
            r = r4d_run(bench, f"Trunk<{depth}>/h:{H}/w:{W}", threads, min_time)[clock]
            print(f"R4D {name} {threads} {r:.1f}\nRATIO {name} {threads} {t / r:.3f}", flush=True)
            rows.append(f"| ResNet-{depth} | {threads} | {r:.0f} | {t:.0f} | {how} | {t / r:.2f} |")
    if not args.no_docs:
        write_section(args.docs, "backbone", "bench/compare_backbone.py",
                      ["Against torchvision (PyTorch 1.13, oneDNN convolutions), trunks to layer3, 1x3x384x1248:", ""]
                      + machine + [torch_header(blas, wins), run_description(args, load0), "",
                                   "| trunk | threads | r4d ms | torch ms | torch variant, setting | torch / r4d |",
                                   "|---|---|---|---|---|---|"] + rows)


if __name__ == "__main__":
    main()
