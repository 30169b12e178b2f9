#!/bin/sh
# r4d-reproduce kitti --quick on the shared KITTI labels (the first drive-disjoint fold of
# tools/kitti_splits); exit 77 (skipped) when they are absent. Then tools/calibration_study.py on
# its intervals_R4D-Laplace.csv, which exits non-zero unless its port of r4d's calibration gives
# the coverage the run reported.
tool=$1 out=$2 splits=$3
if [ ! -d "$R4D_KITTI_DIR/label_2" ]; then
    echo "skipped: no KITTI labels at R4D_KITTI_DIR='$R4D_KITTI_DIR'"
    exit 77
fi
set -e
"$tool" kitti --root "$R4D_KITTI_DIR" --folds "$splits" --out "$out" --quick
head -1 "$out/intervals_R4D-Laplace.csv" | grep -qx 'eval_split,set,prediction,truth,raw_below,raw_above'
grep -q ',calibration,' "$out/intervals_R4D-Laplace.csv"
grep -q ',evaluation,' "$out/intervals_R4D-Laplace.csv"
/usr/bin/python3 "$(dirname "$splits")/calibration_study.py" "$out" R4D-Laplace
