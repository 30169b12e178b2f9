#!/usr/bin/python3
"""torchvision ResNet-18/50 trunks (to layer3) at KITTI size next to r4d's bench_cnn.

    /usr/bin/python3 bench/compare_backbone.py --bench build/<dir>/bench/bench_cnn

Times torch 1.13 (oneDNN) in eval mode on 1 and 2 threads, the fastest of eager,
torch.jit.freeze(torch.jit.trace(model)) and torch.jit.freeze(torch.jit.script(model)), and runs
bench_cnn's Trunk benchmarks with R4D_THREADS set the same. Prints
    TORCH <name> <threads> <ms>      R4D <name> <threads> <ms>      RATIO <name> <threads> <torch/r4d>
(RATIO > 1: r4d is faster). Times are CPU time per image for both (the machine is shared).
r4d uses more than one thread only when built with -fopenmp; otherwise its row says so.
"""
import argparse
import json
import subprocess
import os
import time

import torch
import torch.nn as nn
import torchvision

H, W = 384, 1248


def trunk(depth):
    m = getattr(torchvision.models, f"resnet{depth}")(weights=None)
    return nn.Sequential(m.conv1, m.bn1, m.relu, m.maxpool, m.layer1, m.layer2, m.layer3).eval()


def cpu_time(fn, repeats):
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def torch_ms(depth, threads, repeats):
    torch.set_num_threads(threads)
    x = torch.rand(1, 3, H, W)
    model = trunk(depth)
    variants = {"eager": model}
    with torch.no_grad():
        variants["trace+freeze"] = torch.jit.freeze(torch.jit.trace(model, x))
        variants["script+freeze"] = torch.jit.freeze(torch.jit.script(model))
        best = float("inf")
        for v in variants.values():
            for _ in range(2):
                v(x)  # warm-up (and oneDNN's fusion passes)
            best = min(best, cpu_time(lambda: v(x), repeats) / threads)
    return best * 1e3


def r4d_ms(bench, depth, threads):
    env = dict(os.environ, R4D_THREADS=str(threads))
    out = subprocess.run([bench, f"--benchmark_filter=Trunk<{depth}>/h:{H}/w:{W}", "--benchmark_format=json",
                          "--benchmark_min_time=1"], env=env, capture_output=True, text=True, check=True).stdout
    b = json.loads(out)["benchmarks"][0]
    scale = {"ms": 1.0, "us": 1e-3, "ns": 1e-6, "s": 1e3}[b["time_unit"]]
    return b["cpu_time"] * scale / max(1, int(b["threads"])), int(b["threads"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bench", required=True, help="path of the bench_cnn binary")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--depths", type=int, nargs="+", default=[18, 50])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    for depth in args.depths:
        name = f"resnet{depth}_layer3"
        for threads in args.threads:
            t = torch_ms(depth, threads, args.repeats)
            r, used = r4d_ms(args.bench, depth, threads)
            print(f"TORCH {name} {threads} {t:.1f}", flush=True)
            if used != threads:
                print(f"R4D {name} {threads} n/a (bench_cnn runs {used} thread(s): build with -fopenmp)")
                continue
            print(f"R4D {name} {threads} {r:.1f}")
            print(f"RATIO {name} {threads} {t / r:.3f}", flush=True)


if __name__ == "__main__":
    main()
