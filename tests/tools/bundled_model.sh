#!/bin/sh
# The bundled model predicts on data/kitti_sample with the metrics written beside it
# (models/kitti-geometry.sample-metrics.json), to float rounding between CPUs.
#   bundled_model.sh R4D SOURCE_DIR WORK_DIR
set -eu
r4d=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
"$r4d" predict --model kitti-geometry --root "$src/data/kitti_sample" --split sample --out "$work/pred" > "$work/predict.md" \
    2> "$work/predict.log"
# The bundled file carries its parity sample: load checked it (no note that it could not).
if grep -q "note:" "$work/predict.log"; then cat "$work/predict.log"; echo "FAIL: the bundled model was not checked"; exit 1; fi
/usr/bin/python3 - "$src/models/kitti-geometry.sample-metrics.json" "$work/pred/metrics.json" <<'PY'
import json, sys
want, got = (json.load(open(p)) for p in sys.argv[1:3])
assert want["count"] == got["count"], (want["count"], got["count"])
for k in ("lt5", "lt10", "lt15", "abs_rel", "sq_rel", "rmse", "rmse_log"):
    assert abs(want[k] - got[k]) <= 1e-4 * max(1.0, abs(want[k])), (k, want[k], got[k])
print("bundled model on the sample: Abs Rel %.4f, < 10 %% %.3f, as recorded" % (got["abs_rel"], got["lt10"]))
PY
