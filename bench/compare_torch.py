#!/usr/bin/python3
"""r4d's paper head (bench_head) side by side with the PyTorch mirror (tools/torch/r4d_mirror.py).

    R4D_BUILD_DIR=build/release /usr/bin/python3 bench/compare_torch.py [--quick] [--no-docs]

For each figure and for 1 and 2 threads, interleaved (r4d, then torch, on the same shapes), prints
    R4D <name> <threads> <ms>   TORCH <name> <threads> <ms>   RATIO <name> <threads> <torch / r4d>
(RATIO > 1: r4d is faster) and writes the table, with the SGEMM peak and DRAM read bandwidth
bench_head measured in the same run, into the "head" section of docs/performance.md.

PyTorch at its best: torch.set_num_threads(n) for its OpenMP pool AND OpenBLAS's own pool set to
1 thread through threadpoolctl (two pools of 2 threads on 2 cores compete and make small ops 4-20x
slower); tensors are created once, inference under torch.no_grad(). Times are CPU time per call
for both (the machine is shared), the median of the repeats.
"""
import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F
import torchvision
from threadpoolctl import threadpool_limits

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools", "torch"))
import r4d_mirror as m  # noqa: E402

C, STRIDE, MH, MW, IW, IH = 1024, 16, 24, 78, 1248, 384
HEAD_SHAPES = [(1, 1), (1, 2), (1, 5), (1, 10), (1, 20), (1, 50), (8, 50)]


def cpu_ms(fn, repeats, warm=1):
    for _ in range(warm):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append((time.process_time() - t0) * 1e3)
    return statistics.median(times)


def random_box(rng):
    w, h = rng.uniform(16, 400), rng.uniform(16, 200)
    x, y = rng.uniform(0, IW - w), rng.uniform(0, IH - h)
    return (x, y, x + w, y + h)


def frame(targets, refs, image=True, seed=3):
    rng = np.random.default_rng(seed)
    img = rng.uniform(size=(IH, IW, 3)).astype(np.float32) if image else None
    return m.Frame(IW, IH, img, [(random_box(rng), 50.0) for _ in range(targets)],
                   [(random_box(rng), 20.0, "lidar", 1.0) for _ in range(refs)])


class Torch:
    """The mirror's figures. The paper head's model is built once (its FCs are 205 MB each)."""

    def __init__(self):
        torch.manual_seed(0)
        self.model = m.Estimator(m.preset("paper-r4d")).eval()
        self.map = torch.rand(1, C, MH, MW) * 2 - 1

    def figure(self, name, arg, repeats):
        with torch.no_grad():
            if name == "RoiAlign":
                rng = np.random.default_rng(2)
                rois = m.rois([random_box(rng) for _ in range(arg[0])], [0] * arg[0])
                return cpu_ms(lambda: torchvision.ops.roi_align(self.map, rois, (7, 7), 1 / STRIDE, 2, True), repeats)
            if name == "RoiFc":
                x, fc = torch.rand(arg[0], 7 * 7 * C), self.model.nodes[0].fc
                return cpu_ms(lambda: fc(x), repeats)
            if name == "AfterFc":
                T, R = arg
                width = self.model.node_width + self.model.ref_width
                pairs = torch.rand(T, R, width)
                mask = torch.ones(T, R, dtype=torch.bool)

                def after():
                    w = self.model.fusion.weights(pairs, mask)
                    fused = (w.unsqueeze(-1) * pairs).sum(1)
                    head_in = torch.cat([pairs[:, 0, :1024], fused[:, 1024:]], 1)
                    self.model.heads["absolute"](head_in)
                    self.model.heads["relative"](pairs.reshape(T * R, width))
                return cpu_ms(after, repeats)
            if name == "Head":
                f = frame(*arg, image=False)
                return cpu_ms(lambda: self.model([f], features=self.map), repeats)
            if name == "EndToEnd":
                f = frame(1, arg[0])
                return cpu_ms(lambda: self.model([f]), repeats)
        if name == "TrainStep":
            f = frame(*arg, image=False)
            f.targets = [(b, 50.0) for b, _ in f.targets]
            self.model.train()
            params = [p for p in self.model.parameters()]

            def step():
                for p in params:
                    p.grad = None if p.grad is None else p.grad.zero_()
                m.loss_of(_HeadOnly(self.model, self.map), [f]).backward()
            t = cpu_ms(step, repeats)
            self.model.eval()
            return t
        raise KeyError(name)


class _HeadOnly:
    """loss_of's model argument: the mirror with the fixed map instead of the backbone."""

    def __init__(self, model, features):
        self.module, self.features = model, features

    def __call__(self, frames):
        return self.module(frames, features=self.features)


def r4d_figures(bench, threads, pattern, min_time):
    env = dict(os.environ, R4D_THREADS=str(threads))
    out = subprocess.run([bench, f"--benchmark_filter={pattern}", "--benchmark_format=json",
                          f"--benchmark_min_time={min_time}"], env=env, capture_output=True, text=True, check=True)
    res = {}
    for b in json.loads(out.stdout)["benchmarks"]:
        scale = {"ms": 1.0, "us": 1e-3, "ns": 1e-6, "s": 1e3}[b["time_unit"]]
        res[b["name"].split("/iterations")[0]] = dict(b, ms=b["cpu_time"] * scale)
    return res


def r4d_name(name, arg):
    keys = {"RoiAlign": ["boxes"], "RoiFc": ["rows"], "AfterFc": ["targets", "refs"], "Head": ["targets", "refs"],
            "EndToEnd": ["refs"], "TrainStep": ["targets", "refs"]}[name]
    return name + "".join(f"/{k}:{v}" for k, v in zip(keys, arg))


def figures(quick):
    f = [("RoiAlign", (n,)) for n in (10, 50, 200)]
    f += [("RoiFc", (n,)) for n in (1, 2, 6, 11, 51, 400)]
    f += [("AfterFc", s) for s in HEAD_SHAPES]
    f += [("Head", s) for s in HEAD_SHAPES]
    if not quick:
        f += [("EndToEnd", (r,)) for r in (0, 10, 50)] + [("TrainStep", (1, 10))]
    return f


def write_docs(lines, machine):
    path = os.path.join(ROOT, "docs", "performance.md")
    begin, end = "<!-- head:begin (bench/compare_torch.py) -->", "<!-- head:end -->"
    section = "\n".join([begin, "## Head: r4d vs the PyTorch mirror", "", machine, "",
                         "| figure | threads | r4d ms | torch ms | torch / r4d |", "|---|---|---|---|---|"]
                        + lines + [end])
    text = open(path).read() if os.path.exists(path) else "# Performance\n"  # re-read right before editing
    if begin in text:
        text = re.sub(re.escape(begin) + ".*?" + re.escape(end), lambda _: section, text, flags=re.S)
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    with open(path, "w") as fh:
        fh.write(text)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="skip end-to-end and training figures")
    ap.add_argument("--no-docs", action="store_true")
    args = ap.parse_args()
    build = os.environ.get("R4D_BUILD_DIR", os.path.join(ROOT, "build", "release"))
    bench = os.path.join(build, "bench", "bench_head")
    peer = Torch()
    rows, machine = [], ""
    for threads in (1, 2):
        r4d_machine = r4d_figures(bench, threads, "Machine", 0.5)
        peak = next(v for k, v in r4d_machine.items() if "Sgemm" in k)["GFLOPs"]  # GFLOP/s per CPU second
        bw = next(v for k, v in r4d_machine.items() if "Dram" in k)["GBps"]
        used = int(next(iter(r4d_machine.values())).get("threads", 1))
        machine += (f"- {threads} thread(s): SGEMM 2048 (Eigen, in bench_head) {peak:.0f} GFLOP/s; DRAM read "
                    f"{bw:.1f} GB/s; r4d ran {used} thread(s)\n")
        torch.set_num_threads(threads)
        with threadpool_limits(limits=1, user_api="blas"):  # OpenBLAS's pool off: one pool (torch's)
            for name, arg in figures(args.quick):
                r = r4d_figures(bench, threads, "^" + re.escape(r4d_name(name, arg)) + "$", 0.2)
                rm = next(iter(r.values()))["ms"]
                reps = 2 if name in ("EndToEnd", "TrainStep") else args.repeats
                tm = peer.figure(name, arg, reps)
                label = r4d_name(name, arg)
                print(f"R4D {label} {threads} {rm:.3f}\nTORCH {label} {threads} {tm:.3f}\n"
                      f"RATIO {label} {threads} {tm / rm:.2f}", flush=True)
                rows.append(f"| {label} | {threads} | {rm:.2f} | {tm:.2f} | {tm / rm:.2f} |")
    if not args.no_docs:
        write_docs(rows, machine.rstrip("\n") + f"\n- torch {torch.__version__}: torch.set_num_threads(threads), "
                   "any BLAS pool limited to 1 thread (threadpoolctl); this torch's GEMM is "
                   f"BLAS_INFO={'generic' if 'BLAS_INFO=generic' in torch.__config__.show() else 'see torch.__config__'} "
                   "(Debian: libblas.so.3 = netlib reference BLAS unless OpenBLAS is the alternative); "
                   "CPU time per call, median")


if __name__ == "__main__":
    main()
