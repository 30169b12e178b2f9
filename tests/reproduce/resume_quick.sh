#!/bin/sh
# r4d-reproduce sim --resume after a finished quick run (reproduce_sim_main_quick's output): every
# model comes from its training state, so the run trains nothing and gives the same metrics.
set -e
tool=$1 world=$2 out=$3
[ -f "$out/results.json" ] || { echo "no results.json in $out: reproduce_sim_main_quick has not run"; exit 1; }
grep -E '"(abs_rel|lt10|rmse)"' "$out/results.json" > "$out/metrics_before.txt"
log="$out/resume.log"
"$tool" sim --root "$world" --table main --out "$out" --quick --resume > "$log" 2>&1 || { cat "$log"; exit 1; }
grep -E '"(abs_rel|lt10|rmse)"' "$out/results.json" > "$out/metrics_after.txt"
if grep -q "epoch " "$log"; then
    echo "the resumed run trained again:"; grep "epoch " "$log" | head; exit 1
fi
cmp "$out/metrics_before.txt" "$out/metrics_after.txt" || { echo "the resumed run changed the metrics"; exit 1; }
echo "resumed: no training, the same metrics"
