#!/usr/bin/env bash
# Builds the libFuzzer harnesses (clang, R4D_FUZZ=ON) and runs each for a bounded time with its
# seed corpus; exits non-zero on the first crash, sanitizer report or broken invariant.
#
#   fuzz/run.sh [seconds per harness, default 30] [harness names..., default all]
#
# Environment: R4D_FUZZ_BUILD (build folder, default build/fuzz), R4D_FUZZ_WORK (where the
# grown corpora and crash inputs go, default $R4D_FUZZ_BUILD/work), CXX (default clang++),
# R4D_FUZZ_PARALLEL (harnesses run at once, default 1; each is one process on one core).
# Longer local run, e.g. 10 minutes each:   fuzz/run.sh 600
# One harness for an hour on both cores:    fuzz/run.sh 3600 predict   (and see docs/reliability.md)
set -euo pipefail

seconds=${1:-30}
shift || true
names=("$@")
[ ${#names[@]} -gt 0 ] || names=(kitti_labels kitti_calib kitti_tracking image_sets safetensors npy predict tool_args)

root=$(cd "$(dirname "$0")/.." && pwd)
build=${R4D_FUZZ_BUILD:-$root/build/fuzz}
work=${R4D_FUZZ_WORK:-$build/work}

# Line tables are all a sanitizer's stack needs, and much cheaper to compile than full debug info.
cmake -S "$root" -B "$build" -DCMAKE_CXX_COMPILER="${CXX:-clang++}" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only -DNDEBUG" \
    -DR4D_FUZZ=ON -DR4D_BUILD_TESTS=OFF -DR4D_BUILD_APPS=OFF -DR4D_BUILD_EXAMPLES=OFF -DR4D_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$build" -j "${R4D_FUZZ_JOBS:-2}" --target "${names[@]/#/fuzz_}"

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
# One harness for its time; prints one line, or the failing input's report.
fuzz_one() {
    local name=$1 corpus=$work/corpus/$1
    mkdir -p "$corpus" "$work/crashes"
    # New inputs go to the work corpus; the committed seeds are read only.
    if ! "$build/fuzz/fuzz_$name" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
        -artifact_prefix="$work/crashes/$name-" "$corpus" "$root/fuzz/corpus/$name" >"$work/$name.log" 2>&1; then
        echo "fuzz_$name FAILED: input and stack below (log: $work/$name.log)"
        awk '/runtime error|ERROR:|r4d fuzz:|unexpected exception/ { shown = 1 } shown' "$work/$name.log" | head -80
        return 1
    fi
    echo "== fuzz_$name for ${seconds}s: $(grep -E 'stat::number_of_executed_units|Done' "$work/$name.log" | tail -1)"
}

parallel=${R4D_FUZZ_PARALLEL:-1}
status=0
running=0
reap_one() { wait -n || status=1; running=$((running - 1)); }
for name in "${names[@]}"; do
    [ "$running" -lt "$parallel" ] || reap_one
    fuzz_one "$name" &
    running=$((running + 1))
done
while [ "$running" -gt 0 ]; do reap_one; done
exit $status
