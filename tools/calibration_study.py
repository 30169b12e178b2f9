#!/usr/bin/python3
"""Other calibrations of the same out-of-fold predictions, against r4d's (issue 31).

Reads the intervals_<method>.csv that `r4d-reproduce kitti --out DIR` writes (per fold, the
out-of-fold predictions of the training folds each calibration was fitted on, and the fold
reported), refits every calibration below on each fold's calibration rows only, applies it to the
fold's evaluation rows, and prints 90 % coverage and mean 90 % interval score (metres) per true
distance, pooled over the folds:

  r4d               eval::fit_spread_calibration, ported (checked against DIR/results.json)
  fixed %           d (1 -/+ k), eval::fit_fixed_percentage
  * clipped at 40 m the interval's low end raised to the pseudo long-range cut (a target is one
                    no LiDAR measured), for both
  Mondrian          split-conformal per predicted-distance bin, each side on its own
  minimax           r4d's shapes, the pair chosen for the lowest worst-bin score relative to the
                    fixed percentage's on the calibration rows

Usage: calibration_study.py DIR [METHOD]   (METHOD: R4D-Laplace). Needs numpy.
"""
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np

K90 = math.log(10.0)
EDGES = [40.0, 50.0, 60.0, 70.0, math.inf]  # eval::default_bin_edges() with the cut below
CUT = 40.0


def conformal_quantile(z, coverage):
    n = len(z)
    at = int(min(n, math.ceil((n + 1) * coverage))) - 1
    return np.partition(z, at)[at]


def side_scale(side, d, b):
    factor, power, exponent = side
    return d * factor * (b / d) ** power * (d / 50.0) ** exponent


def side_candidates(pred, truth, b, sign):
    """Every shape r4d's fit tries on one side: (side, reach in log distance per target)."""
    log_error = np.log(truth / pred)
    for power in (1.0, 0.5, 0.0):
        for step in range(41):
            s = side_scale((1.0, power, step * 0.05), pred, b)
            z = np.maximum(0, sign * log_error) * pred / (s * K90)
            side = (max(conformal_quantile(z, 0.95), 1e-6), power, step * 0.05)
            yield side, K90 * side_scale(side, pred, b) / pred


def tail_of(below, above, pred, truth, b):
    log_error = np.log(truth / pred)
    s = np.where(log_error < 0, side_scale(below, pred, b), side_scale(above, pred, b))
    ratio = conformal_quantile(np.abs(log_error) * pred / (s * K90), 0.8)
    return float(np.clip(math.log(max(ratio, 1e-12)) / math.log(math.log(5.0) / K90), 0.3, 1.5))


def fit_r4d(pred, truth, b):
    log_error = np.log(truth / pred)
    best = {}
    for sign in (-1, 1):
        score = lambda reach: np.sum(reach + 20 * np.maximum(0, sign * log_error - reach))
        best[sign] = min(side_candidates(pred, truth, b, sign), key=lambda c: score(c[1]))[0]
    return best[-1], best[1], tail_of(best[-1], best[1], pred, truth, b)


def bin_means(values, truth):
    return np.array([values[(truth >= lo) & (truth < hi)].mean() if np.any((truth >= lo) & (truth < hi)) else 0.0
                     for lo, hi in zip(EDGES[:-1], EDGES[1:])])


def fit_minimax(pred, truth, b):
    lo, hi = fixed_interval(fit_fixed(pred, truth), pred, 0.9)
    reference = bin_means(interval_score(lo, hi, truth), truth)
    tables = {}
    for sign in (-1, 1):
        rows = []
        for side, reach in side_candidates(pred, truth, b, sign):
            end = pred * np.exp(sign * reach)
            rows.append((side, bin_means(np.abs(end - pred) + 20 * np.maximum(0, sign * (truth - end)), truth)))
        tables[sign] = rows
    total = np.array([[bb + ba for _, ba in tables[1]] for _, bb in tables[-1]])  # below x above x bins
    keep = reference > 0
    worst = (total[..., keep] / reference[keep]).max(-1)
    i, j = np.unravel_index(np.argmin(worst), worst.shape)
    below, above = tables[-1][i][0], tables[1][j][0]
    return below, above, tail_of(below, above, pred, truth, b)


def r4d_interval(cal, d, b, coverage):
    below, above, tail = cal
    k = K90 * (-math.log1p(-coverage) / K90) ** tail
    return d * np.exp(-k * side_scale(below, d, b) / d), d * np.exp(k * side_scale(above, d, b) / d)


def fit_fixed(pred, truth):
    z = np.abs(pred - truth) / pred
    return conformal_quantile(z, 0.8), conformal_quantile(z, 0.9)


def fixed_interval(k, d, coverage):
    half = k[0] if coverage == 0.8 else k[1]
    return np.maximum(0, d * (1 - half)), d * (1 + half)


def fit_mondrian(pred, truth):
    edges = np.array([0.0, 50.0, 60.0, 70.0, math.inf])  # predicted distance
    r = np.log(truth / pred)
    at = np.clip(np.searchsorted(edges, pred, side="right") - 1, 0, len(edges) - 2)
    q = [(conformal_quantile(np.maximum(0, -r[at == j]), 0.95) if np.any(at == j) else 0.0,
          conformal_quantile(np.maximum(0, r[at == j]), 0.95) if np.any(at == j) else 0.0)
         for j in range(len(edges) - 1)]
    return edges, np.array(q)


def mondrian_interval(fit, d):
    edges, q = fit
    at = np.clip(np.searchsorted(edges, d, side="right") - 1, 0, len(edges) - 2)
    return d * np.exp(-q[at, 0]), d * np.exp(q[at, 1])


def interval_score(lo, hi, truth):
    return hi - lo + 20 * (np.maximum(0, lo - truth) + np.maximum(0, truth - hi))


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    out = Path(sys.argv[1])
    method = sys.argv[2] if len(sys.argv) == 3 else "R4D-Laplace"
    folds = {}
    with open(out / f"intervals_{method}.csv", newline="") as f:
        for row in csv.DictReader(f):
            fold = folds.setdefault(row["eval_split"], {"calibration": [], "evaluation": []})
            fold[row["set"]].append([float(row[k]) for k in ("prediction", "truth", "raw_below", "raw_above")])

    methods = {name: ([], []) for name in ("r4d", "r4d, clipped at 40 m", "fixed %", "fixed %, clipped at 40 m",
                                           "Mondrian", "minimax")}
    truths = []
    for fold in folds.values():
        c, e = np.array(fold["calibration"]), np.array(fold["evaluation"])
        cp, ct, cb = c[:, 0], c[:, 1], (c[:, 2] + c[:, 3]) / 2
        d, y, b = e[:, 0], e[:, 1], (e[:, 2] + e[:, 3]) / 2
        truths.append(y)
        r4d = r4d_interval(fit_r4d(cp, ct, cb), d, b, 0.9)
        fixed = fixed_interval(fit_fixed(cp, ct), d, 0.9)
        for name, (lo, hi) in {
            "r4d": r4d,
            "r4d, clipped at 40 m": (np.maximum(r4d[0], CUT), r4d[1]),
            "fixed %": fixed,
            "fixed %, clipped at 40 m": (np.maximum(fixed[0], CUT), fixed[1]),
            "Mondrian": mondrian_interval(fit_mondrian(cp, ct), d),
            "minimax": r4d_interval(fit_minimax(cp, ct, cb), d, b, 0.9),
        }.items():
            methods[name][0].append(lo)
            methods[name][1].append(hi)
    y = np.concatenate(truths)

    # The port must give what r4d-reproduce reported (pooled 90 % coverage, per bin).
    results = out / "results.json"
    if results.exists():
        lo, hi = (np.concatenate(v) for v in methods["r4d"])
        for line in json.loads(results.read_text())["intervals_by_distance"]:
            if line["model"] != method:
                continue
            a, z = line["condition"].removesuffix(" m").split("-") if "-" in line["condition"] else (
                line["condition"].removesuffix(" m").removesuffix("+"), "inf")
            m = (y >= float(a)) & (y < float(z))
            got = np.mean((lo[m] <= y[m]) & (y[m] <= hi[m]))
            want = line["calibrated"]["coverage90"]
            if m.sum() != line["calibrated"]["count"] or abs(got - want) > 1e-9:
                sys.exit(f"calibration_study: the port of r4d's fit gives {got} in {line['condition']} "
                         f"({m.sum()} targets), r4d-reproduce {want} ({line['calibrated']['count']})")

    names = [f"{a:g}-{z:g} m" if z < math.inf else f"{a:g}+ m" for a, z in zip(EDGES[:-1], EDGES[1:])]
    print(f"90 % intervals pooled over {len(folds)} fold(s) of {out} ({method}): coverage % / mean score (m)\n")
    print("| calibration | all | " + " | ".join(names) + " |")
    print("|---|---|" + "---|" * len(names))
    bins = [np.ones_like(y, dtype=bool)] + [(y >= a) & (y < z) for a, z in zip(EDGES[:-1], EDGES[1:])]
    for name, (lows, highs) in methods.items():
        lo, hi = np.concatenate(lows), np.concatenate(highs)
        cells = [f"{100 * np.mean((lo[m] <= y[m]) & (y[m] <= hi[m])):.1f} / {interval_score(lo[m], hi[m], y[m]).mean():.2f}"
                 if m.any() else "-" for m in bins]
        print(f"| {name} | " + " | ".join(cells) + " |")
    print("\ntargets: " + ", ".join(f"{n} {int(m.sum())}" for n, m in zip(["all"] + names, bins)))


if __name__ == "__main__":
    main()
