#!/bin/sh
# Carves r4d's KITTI evaluation split out of the standard train split (ImageSets/train.txt, 3712
# ids; the val labels are held back): the 5th, 10th, 15th, ... id goes to eval20.txt (742 ids),
# every other id to train80.txt (2970 ids). Deterministic. Unlike the train/val split, this one
# cannot keep the frames of one drive together (the frame-to-drive mapping is not in the data), so
# near-duplicate frames may fall on both sides: eval20 is somewhat easier than KITTI's val split.
# For choosing hyper-parameters without eval20, train80 is carved the same way: every 5th id to
# tune_val.txt (594 ids), the others to tune_fit.txt (2376 ids).
# Usage: tools/kitti_splits/make_splits.sh KITTI_ROOT   (writes next to this script)
set -eu
root=${1:?usage: make_splits.sh KITTI_ROOT}
here=$(dirname "$0")
awk 'NF { if (++n % 5 != 0) print }' "$root/ImageSets/train.txt" > "$here/train80.txt"
awk 'NF { if (++n % 5 == 0) print }' "$root/ImageSets/train.txt" > "$here/eval20.txt"
awk 'NF { if (++n % 5 != 0) print }' "$here/train80.txt" > "$here/tune_fit.txt"
awk 'NF { if (++n % 5 == 0) print }' "$here/train80.txt" > "$here/tune_val.txt"
