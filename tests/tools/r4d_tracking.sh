#!/bin/sh
# The `r4d` command on a tracking root (a few synthetic drives of r4d-sim): geometry-temporal
# trained with and without its own estimates, predicted (each drive streamed) with label_02 lines
# per sequence that keep the input's frames, tracks and boxes, a JSON per frame whose references
# include the track's past, and the same metrics from predict and evaluate; the usage errors of
# the wrong kind of root.
#   r4d_tracking.sh R4D R4D_SIM WORK_DIR
set -eu
r4d=$1 sim=$2 work=$3
py=/usr/bin/python3
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
root="$work/drives"
"$sim" --out "$root" --sequences 4 --length 6 --seed 3 --lighting day --size 320x96 > /dev/null 2>&1 || fail "r4d-sim"

for n in 0 4; do
    "$r4d" train --root "$root" --split train --model geometry-temporal --estimates $n --epochs 3 \
        --out "$work/t$n.safetensors" > "$work/train$n.json" 2> "$work/train$n.log" || { cat "$work/train$n.log"; fail "train --estimates $n"; }
    "$r4d" predict --model "$work/t$n.safetensors" --root "$root" --split val --out "$work/pred$n" \
        > "$work/predict$n.md" 2> "$work/predict$n.log" || { cat "$work/predict$n.log"; fail "predict --estimates $n"; }
    "$r4d" evaluate --model "$work/t$n.safetensors" --root "$root" --split val --out "$work/eval$n" > "$work/eval$n.md"
done
# With estimates the model trained on drives streamed by two models of the other half.
[ "$(grep -c 'streams half' "$work/train4.log")" -ge 2 ] || fail "no training of the two streaming models"
! grep -q 'streams half' "$work/train0.log" || fail "--estimates 0 trained streaming models"

"$py" - "$root" "$work" <<'PY'
import glob, json, os, sys
root, work = sys.argv[1], sys.argv[2]
val = open(os.path.join(root, "ImageSets", "val.txt")).read().split()
def lines(path):
    return [l.split() for l in open(path).read().splitlines() if l.strip()]
for n, estimates in ((0, False), (4, True)):
    pred = os.path.join(work, "pred%d" % n)
    kinds = {}
    for seq in val:
        out = lines(os.path.join(pred, seq + ".txt"))
        truth = {(l[0], l[1]): l for l in lines(os.path.join(root, "label_02", seq + ".txt"))}
        assert out, "no predictions for sequence " + seq
        for l in out:
            t = truth[(l[0], l[1])]                     # the input's frame and track
            assert l[2] == t[2] and l[6:10] == t[6:10], (l, t)  # class and box kept
            frame = json.load(open(os.path.join(pred, seq, l[0] + ".json")))
            target = [x for x in frame["targets"] if x["track"] == int(l[1])]
            assert len(target) == 1, (seq, l[:2])
            target = target[0]
            assert abs(float(l[15]) - target["distance"]) < 1e-6 * target["distance"] + 1e-9, (l[15], target["distance"])
            for r in target["references"]:
                kinds[r["kind"]] = kinds.get(r["kind"], 0) + 1
                if r["kind"] in ("past", "estimate"):
                    assert r["past"]["track"] == target["track"], r    # the target's own track only
                    assert r["past"]["measured"] == (r["kind"] == "past") and r["past"]["age"] > 0, r
    assert kinds.get("past", 0) > 0 and kinds.get("lidar", 0) > 0, kinds
    assert (kinds.get("estimate", 0) > 0) == estimates, (n, kinds)
    # predict's metrics are evaluate's (the time per target aside)
    a, b = (json.load(open(os.path.join(work, d, "metrics.json"))) for d in ("pred%d" % n, "eval%d" % n))
    for m in (a, b): m.pop("seconds_per_target", None)
    assert a == b, "predict and evaluate disagree for --estimates %d" % n
PY
[ $? = 0 ] || fail "the predictions"

# geometry-temporal-laplace: its spread calibrated on a drive it did not train on, as it streams
# it; every prediction on val has its intervals, and its own estimates carry their spread on.
head -n 2 "$root/ImageSets/train.txt" > "$root/ImageSets/fit.txt"
tail -n +3 "$root/ImageSets/train.txt" > "$root/ImageSets/cal.txt"
[ -s "$root/ImageSets/cal.txt" ] || fail "no drive left to calibrate on"
"$r4d" train --root "$root" --split fit --calibration-split cal --model geometry-temporal-laplace --epochs 3 \
    --out "$work/tl.safetensors" > /dev/null 2> "$work/train_l.log" || { cat "$work/train_l.log"; fail "train geometry-temporal-laplace"; }
grep -q "spread calibrated on" "$work/train_l.log" || fail "geometry-temporal-laplace was not calibrated: $(cat "$work/train_l.log")"
"$r4d" predict --model "$work/tl.safetensors" --root "$root" --split val --out "$work/pred_l" > /dev/null 2> "$work/pred_l.log" ||
    { cat "$work/pred_l.log"; fail "predict geometry-temporal-laplace"; }
"$py" - "$work/pred_l" <<'PY'
import glob, json, sys
targets = estimates = 0
for path in glob.glob(sys.argv[1] + "/*/*.json"):
    for t in json.load(open(path))["targets"]:
        targets += 1
        lo, hi = t["interval90"]
        assert 0 < lo < t["distance"] < hi and t["interval80"][0] >= lo and t["interval80"][1] <= hi, t
        for r in t["references"]:
            if r["kind"] == "estimate":
                estimates += 1
                assert r["past"]["spread"] > 0, r   # the estimate's own spread, carried on
assert targets > 0 and estimates > 0, (targets, estimates)
PY
[ $? = 0 ] || fail "geometry-temporal-laplace's intervals"

# The wrong kind of root, or a flag of another model: usage errors (status 2) that say so.
expect2() {
    pattern=$1; shift
    set +e
    "$@" > /dev/null 2> "$work/err.txt"
    status=$?
    set -e
    [ "$status" = 2 ] || fail "$* gave status $status, not 2"
    grep -q "$pattern" "$work/err.txt" || fail "$*: $(cat "$work/err.txt")"
}
sample="$(dirname "$0")/../../data/kitti_sample"
expect2 "reads a tracking root" "$r4d" train --root "$sample" --split sample --model geometry-temporal --out "$work/x.safetensors"
expect2 "reads a tracking root" "$r4d" evaluate --model "$work/t0.safetensors" --root "$sample" --split sample
expect2 "belongs to the temporal models" "$r4d" train --root "$root" --split train --model geometry --estimates 2 --out "$work/x.safetensors"
expect2 "has none (an image model has)" "$r4d" train --root "$root" --split train --model geometry --engine reference --out "$work/x.safetensors"
expect2 "has none (an image model has)" "$r4d" train --root "$root" --split train --model geometry --precision bf16 --out "$work/x.safetensors"
expect2 "is a tracking root" "$r4d" evaluate --model "$work/t0.safetensors" --root "$root" --split val --targets "$root"
echo "r4d on a tracking root: ok"
