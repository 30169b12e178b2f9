#!/bin/sh
# r4d-reproduce kitti --quick on the shared KITTI labels (the first drive-disjoint fold of
# tools/kitti_splits); exit 77 (skipped) when they are absent.
tool=$1 out=$2 splits=$3
if [ ! -d "$R4D_KITTI_DIR/label_2" ]; then
    echo "skipped: no KITTI labels at R4D_KITTI_DIR='$R4D_KITTI_DIR'"
    exit 77
fi
exec "$tool" kitti --root "$R4D_KITTI_DIR" --folds "$splits" --out "$out" --quick
