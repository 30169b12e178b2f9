#!/usr/bin/python3
"""Frames per second end to end: r4d (bench_head's Frame/...) against the PyTorch mirror, both at
their best, in fp32 and in bf16, with the machine's GEMM peaks measured in the same run.

    R4D_BUILD_DIR=build/omp /usr/bin/python3 bench/compare_frame.py [--quick] [--no-docs]

A frame is a KITTI-sized image (1 x 3 x 384 x 1248) through the trunk (ResNet-18 or ResNet-50 to
layer3) and the paper head (RoiEmbedding<1024>, UnionEmbedding<1024>, GeoDistance<256>,
Attention<2,256>, both heads) with T targets and R references: 1 x 0, 1 x 50 and 8 x 50.

r4d runs three inference modes of one binary (Estimator::set_weight_precision): fp32 with its own
code (the reference), fp32 with oneDNN's convolutions, and bf16 (oneDNN's bf16 convolutions, bf16
ROI FCs). R4D_BUILD_DIR must be configured with oneDNN (libdnnl-dev) and -DR4D_OPENMP=ON for the
2-thread rows.

Torch at its best, per row, on the same threads (compare_torch.py's thread settings, fastest kept):
  fp32: the mirror eager, and with its trunk torch.jit.trace+freeze (oneDNN convolutions with
        fused BatchNorm and ReLU);
  bf16: CPU autocast (torch.autocast("cpu", torch.bfloat16): oneDNN bf16 convolutions and
        matmuls), eager, with a channels-last trunk, and with a trunk traced and frozen under
        autocast; variants that torch cannot run are left out (and said).
Each r4d figure is Google Benchmark's wall time, each torch figure the median of the repeats after
two warm-up calls. Writes the table into the "frame" section of docs/performance.md.
"""
import argparse
import copy
import dataclasses
import os
import sys

import torch

from compare_torch import (ROOT, best_torch_ms, frame, r4d_figures, run_description, setting_name,
                           torch_header, torch_on_openblas, warn_if_netlib, write_section)

sys.path.insert(0, os.path.join(ROOT, "tools", "torch"))
import r4d_mirror as m  # noqa: E402

SHAPES = [(1, 0), (1, 50), (8, 50)]
MODES = {0: "fp32 (r4d's own)", 1: "fp32 (oneDNN)", 2: "bf16"}


class Bf16Autocast(torch.nn.Module):
    """A module run under torch's CPU bf16 autocast, its output back in fp32."""

    def __init__(self, module):
        super().__init__()
        self.module = module

    def forward(self, x):
        with torch.autocast("cpu", dtype=torch.bfloat16):
            return self.module(x).float()


def torch_variants(depth, frames, bf16):
    """{name: no-argument call} of one frame through the mirror, torch's ways of running it.

    bf16 runs what r4d runs in bf16 under torch's autocast: the trunk and the ROI FCs. (Torch 1.13
    cannot run the whole mirror under autocast: its LayerNorm refuses bf16 inputs with fp32
    weights, and torchvision's roi_align a bf16 map with fp32 boxes; the rest is small.)"""
    torch.manual_seed(0)
    model = m.Estimator(m.preset("paper-r4d") if depth == 50 else
                        dataclasses.replace(m.preset("paper-r4d"), depth=18)).eval()
    if bf16:
        for part in [model.nodes[0]] + [e for e in model.edges if isinstance(e, m.RoiFc)]:
            part.fc = Bf16Autocast(part.fc)
    images = model.images(frames)
    out = {}

    def with_trunk(trunk, channels_last=False):
        x = images.contiguous(memory_format=torch.channels_last) if channels_last else images

        def run():
            with torch.no_grad():
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                    features = trunk(x).float()
                model(frames, features=features)
        return run

    out["eager"] = with_trunk(model.backbone)
    with torch.no_grad():
        if not bf16:
            # (the mirror's trunk loops over its stages: script cannot compile it; the traced graph
            # is the same static graph and freezes to the same oneDNN fusions)
            out["trace+freeze"] = with_trunk(torch.jit.freeze(torch.jit.trace(model.backbone.eval(), images)))
            return out
        last = copy.deepcopy(model.backbone).to(memory_format=torch.channels_last).eval()
        out["channels-last"] = with_trunk(last, channels_last=True)
        try:
            with torch.autocast("cpu", dtype=torch.bfloat16, cache_enabled=False):
                traced = torch.jit.freeze(torch.jit.trace(last, images.contiguous(memory_format=torch.channels_last)))
                traced(images.contiguous(memory_format=torch.channels_last))
            out["channels-last trace+freeze"] = with_trunk(traced, channels_last=True)
        except Exception as e:  # noqa: BLE001 - torch's own limitation, reported
            print(f"NOTE torch cannot trace+freeze the trunk under autocast: {type(e).__name__}", file=sys.stderr)
    return out


def best_torch(variants, threads, blas, repeats):
    best = None
    for name, fn in variants.items():
        try:
            ms, s = best_torch_ms(fn, threads, blas, repeats, "wall", warm=2)
        except Exception as e:  # noqa: BLE001
            print(f"NOTE torch variant {name} failed: {type(e).__name__}: {e}", file=sys.stderr)
            continue
        if best is None or ms < best[0]:
            best = (ms, name, s)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=None, help="torch repeats (default 3, --quick 1)")
    ap.add_argument("--quick", action="store_true", help="ResNet-50 only, fewer repeats (a trial run)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--depths", type=int, nargs="+", default=None)
    ap.add_argument("--docs", default=os.path.join(ROOT, "docs", "performance.md"))
    ap.add_argument("--no-docs", action="store_true")
    args = ap.parse_args()
    args.clock = "wall"
    args.repeats = args.repeats or (1 if args.quick else 3)
    depths = args.depths or ([50] if args.quick else [18, 50])
    load0 = os.getloadavg()[0]
    build = os.environ.get("R4D_BUILD_DIR", os.path.join(ROOT, "build", "release"))
    bench = os.path.join(build, "bench", "bench_head")
    blas = torch_on_openblas()
    warn_if_netlib(blas)
    min_time = 0.2 if args.quick else 0.5

    machine, trunk_rows, rows, wins, used = [], [], [], {}, {}
    for threads in args.threads:
        r = r4d_figures(bench, threads, "^Machine(_SgemmPeak|/GemmOnednn)", 0.5)
        used[threads] = int(next(iter(r.values())).get("threads", 1))
        per = (lambda b: b["cpu"] / b["wall"])  # the counters are rates per CPU second
        sgemm = next(v for k, v in r.items() if "Sgemm" in k)
        fp32 = r.get("Machine/GemmOnednn/bf16:0")
        bf16 = r.get("Machine/GemmOnednn/bf16:1")
        peak = {t: (b["GFLOPs"] * per(b) if b and "GFLOPs" in b else None) for t, b in (("fp32", fp32), ("bf16", bf16))}
        used_line = f"r4d ran {used[threads]} thread(s)"
        machine.append(f"- R4D_THREADS={threads}: GEMM 2048^3 peaks: Eigen fp32 {sgemm['GFLOPs'] * per(sgemm):.0f}, "
                       + ", ".join(f"oneDNN {t} {v:.0f}" for t, v in peak.items() if v)
                       + f" GFLOP/s ({bf16.get('label', '') if bf16 else 'no oneDNN'}); {used_line}")
        print("MACHINE " + machine[-1][2:], flush=True)
        if used[threads] != threads:
            continue
        for depth in depths:
            t = r4d_figures(bench, threads, f"^Trunk/depth:{depth}/", min_time)
            for mode, label in MODES.items():
                b = t.get(f"Trunk/depth:{depth}/mode:{mode}")
                if not b or "GFLOPs" not in b:
                    continue
                rate = b["GFLOPs"] * per(b)
                ref = peak["bf16"] if mode == 2 else peak["fp32"]
                share = f"{100 * rate / ref:.0f} %" if ref else "n/a"
                trunk_rows.append(f"| ResNet-{depth} | {threads} | {label} | {b['wall']:.1f} | {rate:.0f} | {share} |")
                print(f"TRUNK ResNet-{depth} {threads} {label} {b['wall']:.1f} ms {rate:.0f} GFLOP/s {share}", flush=True)

    for depth in depths:
        for T, R in SHAPES:
            frames = [frame(T, R)]
            for bf16 in (False, True):
                variants = torch_variants(depth, frames, bf16)
                for threads in args.threads:
                    if used.get(threads) != threads:
                        continue
                    f = r4d_figures(bench, threads, f"^Frame/depth:{depth}/targets:{T}/refs:{R}/mode:", min_time)
                    tm, variant, s = best_torch(variants, threads, blas, args.repeats)
                    wins.setdefault(threads, {}).setdefault(s, 0)
                    wins[threads][s] += 1
                    modes = [2] if bf16 else [0, 1]
                    for mode in modes:
                        b = f.get(f"Frame/depth:{depth}/targets:{T}/refs:{R}/mode:{mode}")
                        if not b or b.get("error_occurred"):
                            rows.append(f"| ResNet-{depth} | {T} x {R} | {threads} | {MODES[mode]} | n/a | "
                                        f"{tm:.0f} | {variant}, {setting_name(s)} | n/a |")
                            continue
                        r = b["wall"]
                        rows.append(f"| ResNet-{depth} | {T} x {R} | {threads} | {MODES[mode]} | {r:.0f} ({1e3 / r:.1f}) | "
                                    f"{tm:.0f} ({1e3 / tm:.1f}) | {variant}, {setting_name(s)} | {tm / r:.2f} |")
                        print(f"FRAME ResNet-{depth} {T}x{R} {threads} {MODES[mode]} r4d {r:.1f} torch {tm:.1f} "
                              f"({variant}, {setting_name(s)}) ratio {tm / r:.2f}", flush=True)
    if not args.no_docs:
        write_section(args.docs, "frame", "bench/compare_frame.py",
                      ["## Frames end to end: r4d vs the PyTorch mirror, fp32 and bf16", ""] + machine
                      + [torch_header(blas, wins), run_description(args, load0), "",
                         "The trunks alone (bench_head `Trunk/...`; share: of the oneDNN GEMM peak of the same precision):", "",
                         "| trunk | threads | mode | ms | GFLOP/s | share of GEMM peak |", "|---|---|---|---|---|---|"]
                      + trunk_rows
                      + ["", "Frames (ms per frame, frames per second in brackets; torch / r4d > 1: r4d is faster; "
                         "bf16 rows are against torch's bf16 autocast):", "",
                         "| trunk | targets x refs | threads | r4d mode | r4d ms (fps) | torch ms (fps) | torch variant, setting | torch / r4d |",
                         "|---|---|---|---|---|---|---|---|"] + rows)


if __name__ == "__main__":
    main()
