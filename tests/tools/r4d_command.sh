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
# One line, ending with where the usage is (not the whole usage text).
[ "$(wc -l < "$work/err.txt")" = 1 ] || fail "a usage error of more than one line: $(cat "$work/err.txt")"
grep -q "(r4d train --help)$" "$work/err.txt" || fail "the usage error does not point to r4d train --help"

"$r4d" predict --model "$work/tiny.safetensors" --root "$root" --split sample --out "$work/pred" \
    > "$work/predict.md" 2> "$work/predict.log" || { cat "$work/predict.log"; fail "predict"; }
"$r4d" evaluate --model "$work/tiny.safetensors" --root "$root" --split sample --out "$work/eval" > "$work/eval.md"
grep -q "Abs Rel" "$work/eval.md" || fail "evaluate printed no metrics"
# --out's charts, as SVG and PNG.
for chart in scatter per_range; do
    grep -q "<svg" "$work/eval/$chart.svg" || fail "no $chart.svg"
    head -c 8 "$work/eval/$chart.png" | od -An -c | grep -q "P   N   G" || fail "no $chart.png"
done
# A model saved from C++ with plain est.save(path) (its metadata only the estimator's own
# r4d.signature, r4d.format and r4d.sample: here the trained file with the rest removed) opens
# as its composition, read with the default data options (those it was trained with), and
# predicts as the file with metadata did.
"$py" - "$src/tools/torch" "$work/tiny.safetensors" "$work/plain.safetensors" <<'PY'
import sys
sys.path.insert(0, sys.argv[1])
import r4d_mirror as m
tensors, meta = m.read_safetensors(sys.argv[2])
assert "r4d.model" in meta and "r4d.data" in meta, sorted(meta)
plain = {k: v for k, v in meta.items() if k in ("r4d.signature", "r4d.format", "r4d.sample")}
m.write_safetensors(sys.argv[3], tensors, plain)
PY
"$r4d" predict --model "$work/plain.safetensors" --root "$root" --split sample --out "$work/pred_plain" \
    > "$work/predict_plain.md" 2> "$work/predict_plain.log" || { cat "$work/predict_plain.log"; fail "predict with a plain save() file"; }
for f in "$work"/pred/*; do
    case $(basename "$f") in metrics.*) continue ;; esac  # these name the model file
    cmp -s "$f" "$work/pred_plain/$(basename "$f")" || fail "the plain save() file predicted otherwise: $(basename "$f")"
done
grep -q '"model": "geometry"' "$work"/pred_plain/*.json || fail "the plain save() file was not found to be geometry"
# --precision bf16 on a geometry model: nothing runs in bf16 (no trunk, no ROI FC), a note says
# so, and the metrics are fp32's; an unknown precision is a usage error.
"$r4d" evaluate --model "$work/tiny.safetensors" --root "$root" --split sample --precision bf16 \
    > "$work/eval_bf16.md" 2> "$work/eval_bf16.log" || { cat "$work/eval_bf16.log"; fail "evaluate --precision bf16"; }
grep -q "no part that runs in bf16" "$work/eval_bf16.log" || fail "no note for bf16 on a geometry model"
cmp -s "$work/eval.md" "$work/eval_bf16.md" || fail "bf16 on a geometry model changed the metrics"
set +e
"$r4d" evaluate --model "$work/tiny.safetensors" --root "$root" --split sample --precision fp16 2> "$work/err_p.txt"
status=$?
set -e
[ "$status" = 2 ] || fail "--precision fp16 gave status $status, not 2"
grep -q "^r4d: --precision is fp32 or bf16, got 'fp16' (r4d evaluate --help)$" "$work/err_p.txt" ||
    fail "--precision fp16: $(cat "$work/err_p.txt")"
# The one parser: a flag twice, an integer that is not one, --help and --version (exit 0).
set +e
"$r4d" evaluate --model "$work/tiny.safetensors" --root "$root" --root "$root" --split sample 2> "$work/err_twice.txt"
status=$?
"$r4d" train --root "$root" --split sample --model geometry --out "$work/y.safetensors" --epochs 2.9 2> "$work/err_epochs.txt"
status_epochs=$?
set -e
[ "$status" = 2 ] || fail "a flag given twice gave status $status, not 2"
grep -q "^r4d: --root given twice (r4d evaluate --help)$" "$work/err_twice.txt" || fail "twice: $(cat "$work/err_twice.txt")"
[ "$status_epochs" = 2 ] || fail "--epochs 2.9 gave status $status_epochs, not 2"
grep -q "^r4d: --epochs needs an integer, got '2.9' (r4d train --help)$" "$work/err_epochs.txt" ||
    fail "--epochs 2.9: $(cat "$work/err_epochs.txt")"
[ ! -e "$work/y.safetensors" ] || fail "--epochs 2.9 trained a model"
"$r4d" --help | head -n 1 | grep -q "^usage: r4d models" || fail "r4d --help"
"$r4d" train --help | grep -q -- "--epochs N" || fail "r4d train --help does not list --epochs"
"$r4d" --version | grep -Eq "^r4d [0-9]+\.[0-9]+\.[0-9]+$" || fail "r4d --version: $("$r4d" --version)"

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

# The uncertainty head: trained on the sample's first ten frames, calibrated on the other ten
# (train refuses a calibration split that shares frames with the training split; this checks the
# mechanics, not the calibration), intervals in predict's JSON and evaluate's metrics.
cp -r "$root" "$work/halves"
head -n 10 "$root/ImageSets/sample.txt" > "$work/halves/ImageSets/first.txt"
tail -n +11 "$root/ImageSets/sample.txt" > "$work/halves/ImageSets/second.txt"
"$r4d" train --root "$work/halves" --split first --model geometry-laplace --calibration-split second \
    --out "$work/laplace.safetensors" --epochs 4 > "$work/laplace.json" 2> "$work/laplace.log" ||
    { cat "$work/laplace.log"; fail "train geometry-laplace"; }
grep -q "spread calibrated on" "$work/laplace.log" || fail "no calibration line"
"$r4d" predict --model "$work/laplace.safetensors" --root "$root" --split sample --out "$work/pred_laplace" \
    > "$work/pred_laplace.md" 2> "$work/pred_laplace.log" || { cat "$work/pred_laplace.log"; fail "predict laplace"; }
grep -q "90 % covers" "$work/pred_laplace.md" || fail "no interval metrics printed"
! grep -q "note:" "$work/pred_laplace.log" || fail "a freshly written model file gave a note: $(cat "$work/pred_laplace.log")"
set +e
"$r4d" train --root "$root" --split sample --model geometry --calibration-split sample --out "$work/x.safetensors" \
    2> "$work/err_calibration.txt"
status=$?
set -e
[ "$status" = 1 ] || fail "--calibration-split on a model without an uncertainty head gave status $status"
grep -q "has no uncertainty head" "$work/err_calibration.txt" || fail "the error does not say why"

# A model file with one altered value is refused when loaded (its parity sample no longer comes
# out), and loads with --no-sample-check.
"$py" - "$src/tools/torch" "$work/laplace.safetensors" "$work/altered.safetensors" <<'PY'
import sys
sys.path.insert(0, sys.argv[1])
import r4d_mirror as m
tensors, meta = m.read_safetensors(sys.argv[2])
tensors = {k: v.copy() for k, v in tensors.items()}
tensors["heads.laplace.mlp.layers.2.linear.bias"][0] += 0.05
m.write_safetensors(sys.argv[3], tensors, meta)
PY
set +e
"$r4d" evaluate --model "$work/altered.safetensors" --root "$root" --split sample > /dev/null 2> "$work/err_altered.txt"
status=$?
set -e
[ "$status" = 1 ] || fail "an altered model file gave status $status, not 1"
grep -q "parity sample: the largest difference is" "$work/err_altered.txt" || fail "the refusal does not name the difference: $(cat "$work/err_altered.txt")"
"$r4d" evaluate --model "$work/altered.safetensors" --root "$root" --split sample --no-sample-check > /dev/null \
    2> "$work/altered.log" || fail "--no-sample-check did not load the altered file"

"$py" - "$root" "$work" <<'PY'
import json, os, sys
root, work = sys.argv[1], sys.argv[2]
n = 0
for name in sorted(os.listdir(os.path.join(work, "pred_laplace"))):
    if not name.endswith(".json") or name == "metrics.json":
        continue
    for t in json.load(open(os.path.join(work, "pred_laplace", name)))["targets"]:
        lo, hi = t["interval90"]
        lo8, hi8 = t["interval80"]
        assert t["spread"] > 0 and lo <= lo8 <= t["distance"] <= hi8 <= hi, t
        n += 1
m = json.load(open(os.path.join(work, "pred_laplace", "metrics.json")))
iv = m["intervals"]
assert 0 <= iv["coverage80"] <= iv["coverage90"] <= 1 and iv["width90"] > iv["width80"] > 0, iv
print("r4d command, uncertainty head: %d targets with intervals; 90 %% coverage %.2f" % (n, iv["coverage90"]))
PY

# --draw: one picture per frame with targets (every target drawn, a legend strip below the image),
# here with the uncertainty head's intervals.
"$r4d" predict --model "$work/laplace.safetensors" --root "$root" --split sample --out "$work/pred_draw" --draw "$work/draw" \
    > /dev/null 2> "$work/draw.log" || { cat "$work/draw.log"; fail "predict --draw"; }
"$py" - "$work" <<'PY'
import json, os, struct, sys
work = sys.argv[1]
with_targets = sorted(n[:-5] for n in os.listdir(os.path.join(work, "pred_draw"))
                      if n.endswith(".json") and n != "metrics.json"
                      and json.load(open(os.path.join(work, "pred_draw", n)))["targets"])
pictures = sorted(n[:-4] for n in os.listdir(os.path.join(work, "draw")))
assert pictures == with_targets and pictures, (pictures, with_targets)
for name in pictures:
    head = open(os.path.join(work, "draw", name + ".png"), "rb").read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n", name
    width, height = struct.unpack(">II", head[16:24])
    assert width >= 1000 and height == 375 + 40, (name, width, height)  # the sample's frame size, the legend
print("r4d predict --draw: %d pictures" % len(pictures))
PY
