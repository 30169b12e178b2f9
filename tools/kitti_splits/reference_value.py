#!/usr/bin/python3
"""Do references carry information beyond the target's own box on KITTI labels?

An estimator-independent check on the drive-disjoint folds of this folder: gradient-boosted
trees (scikit-learn, Debian's python3-sklearn) predict log distance of the pseudo long-range
targets (Car, Van, Truck at z >= 40 m) from feature sets with and without reference cues, and
are scored like r4d-reproduce kitti (each fold evaluated by a model trained on the other four;
mean and standard deviation of "< 10 %" and Abs Rel over the folds, 3 seeds).

Usage: /usr/bin/python3 tools/kitti_splits/reference_value.py KITTI_ROOT
"""
import os
import sys

import numpy as np
from sklearn.ensemble import HistGradientBoostingRegressor

VEHICLES = ("Car", "Van", "Truck")
CUTOFF = 40.0
HERE = os.path.dirname(os.path.abspath(__file__))


def read_frame(root, frame_id):
    objects = []
    with open(os.path.join(root, "label_2", frame_id + ".txt")) as f:
        for line in f:
            t = line.split()
            if t and t[0] in VEHICLES:
                objects.append((t[0], [float(v) for v in t[4:8]], float(t[13])))
    with open(os.path.join(root, "calib", frame_id + ".txt")) as f:
        p2 = next(line.split()[1:13] for line in f if line.startswith("P2:"))
    return objects, float(p2[0]), float(p2[6])


def target_rows(root, ids):
    """Per target: size and class (f/h, f/w, class) and reference cues (NaN without references)."""
    rows, distances = [], []
    for frame_id in ids:
        objects, focal, cy = read_frame(root, frame_id)
        refs = [o for o in objects if 0 < o[2] < CUTOFF]
        # Horizon row implied by each reference for KITTI's 1.65 m camera height.
        horizon = np.median([b[3] - focal * 1.65 / z for _, b, z in refs]) if refs else np.nan
        for kind, (x1, y1, x2, y2), z in objects:
            if z < CUTOFF:
                continue
            h, w = y2 - y1, x2 - x1
            size = [focal / h, focal / w, VEHICLES.index(kind)]
            if refs:
                _, rb, rz = min(refs, key=lambda r: ((r[1][0] + r[1][2] - x1 - x2) ** 2 +
                                                     (r[1][1] + r[1][3] - y1 - y2) ** 2))
                cues = [horizon - cy, y2 - cy, rz, rz * (rb[3] - rb[1]) / h, len(refs),
                        focal * 1.65 / max(y2 - horizon, 1.0)]
            else:
                cues = [np.nan] * 6
            rows.append(size + cues)
            distances.append(z)
    return np.array(rows), np.array(distances)


FEATURE_SETS = {
    "box size and class": [0, 1, 2],
    "+ horizon from references, bottom edge": [0, 1, 2, 3, 4],
    "+ ground-plane estimate from references": [0, 1, 2, 8],
    "+ nearest reference (distance, height ratio), count, all the above": list(range(9)),
}


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "..", "shared", "data", "kitti")
    folds = []
    for k in range(5):
        with open(os.path.join(HERE, f"fold_{k}.txt")) as f:
            folds.append(target_rows(root, [line.strip() for line in f if line.strip()]))
    print("| features | < 10 % | Abs Rel |\n|---|---|---|")
    for name, cols in FEATURE_SETS.items():
        lt10, abs_rel = [], []
        for seed in range(3):
            for k in range(5):
                x_train = np.concatenate([folds[j][0] for j in range(5) if j != k])[:, cols]
                d_train = np.concatenate([folds[j][1] for j in range(5) if j != k])
                model = HistGradientBoostingRegressor(max_iter=200, learning_rate=0.05, random_state=seed)
                model.fit(x_train, np.log(d_train))
                x_eval, d_eval = folds[k][0][:, cols], folds[k][1]
                rel = np.abs(np.exp(model.predict(x_eval)) - d_eval) / d_eval
                lt10.append(100 * np.mean(rel < 0.1))
                abs_rel.append(100 * np.mean(rel))
        print(f"| {name} | {np.mean(lt10):.1f} ± {np.std(lt10, ddof=1):.1f} | "
              f"{np.mean(abs_rel):.2f} ± {np.std(abs_rel, ddof=1):.2f} |")


if __name__ == "__main__":
    main()
