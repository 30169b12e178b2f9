#!/bin/sh
# The `r4d` command end to end on data/kitti_sample: a tiny model trained (its training state
# removed once the model is written), predictions written in KITTI format with a JSON per frame
# whose numbers agree with the label lines and the input labels, and evaluated.
#   r4d_command.sh R4D SOURCE_DIR WORK_DIR
set -eu
r4d=$1 src=$2 work=$3
py=/usr/bin/python3
rm -rf "$work" && mkdir -p "$work"
root="$src/data/kitti_sample"
fail() { echo "FAIL: $*"; exit 1; }

"$r4d" models > "$work/models.txt"
grep -q "^  geometry " "$work/models.txt" || fail "r4d models does not list geometry"
grep -q "kitti-geometry" "$work/models.txt" || fail "r4d models does not list the bundled model"

# Train 4 epochs; the state file is gone once the model is written.
"$r4d" train --root "$root" --split sample --model geometry --out "$work/tiny.safetensors" --epochs 4 \
    > "$work/train.json" 2> "$work/train.log" || { cat "$work/train.log"; fail "train"; }
[ -s "$work/tiny.safetensors" ] || fail "no model file"
[ ! -e "$work/tiny.safetensors.state" ] || fail "the training state was left behind"
grep -q "epoch 4/4" "$work/train.log" || fail "no progress line per epoch without a terminal"

# A wrong argument is a usage error (status 2) before any work.
set +e
"$r4d" train --root "$root" --split sample --model no-such-model --out "$work/x.safetensors" 2> "$work/err.txt"
status=$?
set -e
[ "$status" = 2 ] || fail "an unknown model gave status $status, not 2"
grep -q "unknown model 'no-such-model'" "$work/err.txt" || fail "the error does not name the model"

"$r4d" predict --model "$work/tiny.safetensors" --root "$root" --split sample --out "$work/pred" \
    > "$work/predict.md" 2> "$work/predict.log" || { cat "$work/predict.log"; fail "predict"; }
"$r4d" evaluate --model "$work/tiny.safetensors" --root "$root" --split sample --out "$work/eval" > "$work/eval.md"
grep -q "Abs Rel" "$work/eval.md" || fail "evaluate printed no metrics"

# A detector's boxes as the targets, written as KITTI's 2D results are (3D fields unknown: -1,
# -1000, -10; a score): here the label boxes, so every vehicle no LiDAR reference covers is a
# target, and the far ones match their labels' ground truth.
mkdir -p "$work/detections"
for f in "$root"/label_2/*.txt; do
    awk '$1 != "DontCare" { print $1, -1, -1, -10, $5, $6, $7, $8, -1, -1, -1, -1000, -1000, -1000, -10, 0.9 }' "$f" \
        > "$work/detections/$(basename "$f")"
done
"$r4d" evaluate --model "$work/tiny.safetensors" --root "$root" --split sample --targets "$work/detections" \
    --out "$work/eval_detections" > "$work/eval_detections.md"

"$py" - "$root" "$work" <<'PY'
import json, math, os, sys
root, work = sys.argv[1], sys.argv[2]
ids = [l.strip() for l in open(os.path.join(root, "ImageSets", "sample.txt")) if l.strip()]
targets = 0
for i in ids:
    lines = [l.split() for l in open(os.path.join(work, "pred", i + ".txt")) if l.strip()]
    frame = json.load(open(os.path.join(work, "pred", i + ".json")))
    assert frame["id"] == i and frame["model"] == "geometry", frame
    assert len(lines) == len(frame["targets"]), (i, len(lines), len(frame["targets"]))
    labels = [l.split() for l in open(os.path.join(root, "label_2", i + ".txt")) if l.strip()]
    for fields, t in zip(lines, frame["targets"]):
        assert len(fields) == 15 and fields[0] in ("Car", "Van", "Truck"), fields
        z = float(fields[13])
        assert math.isfinite(z) and z > 0 and abs(z - t["distance"]) < 1e-6, (fields, t)
        # the 2D box is the input's, and the true distance the label's z
        match = [l for l in labels if l[4:8] == fields[4:8]]
        assert match and abs(float(match[0][13]) - t["true_distance"]) < 1e-9, (fields, match)
        for r in t["references"]:
            assert r["kind"] == "lidar" and r["distance"] > 0 and 0 <= r["weight"] <= 1, r
        if t["references"]:
            assert abs(sum(r["weight"] for r in t["references"]) - 1) < 1e-4, t
        targets += 1
m = json.load(open(os.path.join(work, "eval", "metrics.json")))
p = json.load(open(os.path.join(work, "pred", "metrics.json")))
assert m["count"] == targets == p["count"] and targets > 0, (m["count"], targets)
for k in ("lt5", "lt10", "lt15", "abs_rel", "sq_rel", "rmse", "rmse_log"):
    assert math.isfinite(m[k]) and m[k] == p[k], k
d = json.load(open(os.path.join(work, "eval_detections", "metrics.json")))
assert d["count"] == targets and abs(d["abs_rel"] - m["abs_rel"]) < 1e-9, (d["count"], targets)
print("r4d command: %d frames, %d targets, Abs Rel %.3f; from detections the same" % (len(ids), targets, m["abs_rel"]))
PY
