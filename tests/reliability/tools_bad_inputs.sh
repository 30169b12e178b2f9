#!/usr/bin/env bash
# Hostile inputs for the tools (docs/reliability.md): every case must end, within seconds and
# under a 3 GB address-space limit, with the documented exit status (1 bad data, 2 usage) and ONE
# line on stderr that names the tool and the problem; a previous result must survive.
#   tools_bad_inputs.sh BIN_DIR SOURCE_DIR WORK_DIR
set -u
bin=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
failures=0

# expect NAME STATUS PATTERN COMMAND...: runs COMMAND (20 s, 3 GB), checks its exit status, that
# stderr's first line starts with the tool's name and matches PATTERN (grep -E), and that the
# message is one line (a usage error's, status 2, ends with a pointer to a --help).
expect() {
    local name=$1 status=$2 pattern=$3
    shift 3
    local err="$work/stderr.txt"
    (ulimit -v 3000000; timeout 20 "$@") > /dev/null 2> "$err" < /dev/null
    local got=$?
    local first
    first=$(head -n 1 "$err")
    local lines
    lines=$(grep -c . "$err")
    local ok=1
    [ "$got" = "$status" ] || ok=0
    echo "$first" | grep -Eq "^$(basename "$1"): " || ok=0
    echo "$first" | grep -Eq -- "$pattern" || ok=0
    if [ "$lines" != 1 ]; then ok=0; fi
    if [ "$status" = 2 ]; then echo "$first" | grep -Eq -- " \($(basename "$1")( [a-z-]+)? --help\)$" || ok=0; fi
    if [ $ok = 1 ]; then
        echo "ok   $name: exit $got: $first"
    else
        echo "FAIL $name: expected exit $status and /$pattern/, got exit $got:"
        sed 's/^/       /' "$err" | head -n 5
        failures=$((failures + 1))
    fi
}

# A copy of the KITTI sample to break, one case at a time.
fresh_kitti() {
    rm -rf "$work/kitti" && cp -r "$src/data/kitti_sample" "$work/kitti"
}

fresh_kitti
sed -i '1s/ 69.44 / 1e9 /' "$work/kitti/label_2/000001.txt"
expect "absurd distance (z = 1e9)" 1 "000001.txt:1: field 14 'z': 1e9 m is beyond 1000 m" "$bin/r4d-kitti" stats --root "$work/kitti" --split sample
sed -i '1s/ 1e9 / 1e39 /' "$work/kitti/label_2/000001.txt"
expect "absurd distance (z = 1e39), reproduction" 1 "field 14 'z': 1e39 m is beyond" \
    "$bin/r4d-reproduce" kitti --root "$work/kitti" --train-split sample --eval-split sample --out "$work/out" --quick
sed -i '1s/ 1e39 / 1e300 /' "$work/kitti/label_2/000001.txt"
expect "absurd distance (z = 1e300)" 1 "field 14 'z': 1e300 m is beyond" "$bin/r4d-kitti" stats --root "$work/kitti" --split sample

fresh_kitti
sed -i '1s/^Truck /truck /' "$work/kitti/label_2/000001.txt"
expect "a class outside KITTI's" 1 "000001.txt:1: field 1 'type': unknown class 'truck'" "$bin/r4d-kitti" stats --root "$work/kitti" --split sample

fresh_kitti
sed -i '2s/ 1.67 1.87 3.69 / 1.67 1.87 369 /' "$work/kitti/label_2/000001.txt"
expect "an absurd size" 1 "000001.txt:2: field 11 'l': size 369 m is over 100 m" "$bin/r4d-kitti" stats --root "$work/kitti" --split sample

fresh_kitti
rm "$work/kitti/label_2/000003.txt" && mkdir "$work/kitti/label_2/000003.txt"
expect "a folder where a label file should be" 1 "000003.txt: is a folder, not a label file" "$bin/r4d-kitti" stats --root "$work/kitti" --split sample
fresh_kitti
rm "$work/kitti/calib/000003.txt" && mkdir "$work/kitti/calib/000003.txt"
expect "a folder where a calibration file should be" 1 "000003.txt: is a folder, not a calibration file" "$bin/r4d-kitti" stats --root "$work/kitti" --split sample
fresh_kitti
rm "$work/kitti/label_2/000003.txt" && mkfifo "$work/kitti/label_2/000003.txt"
expect "a FIFO where a label file should be (no hang)" 1 "000003.txt: is not a regular file" "$bin/r4d-kitti" stats --root "$work/kitti" --split sample

ln -sfn "$work/loop_b" "$work/loop_a" && ln -sfn "$work/loop_a" "$work/loop_b"
expect "a --root that is a symlink loop" 1 "loop_a" "$bin/r4d-kitti" stats --root "$work/loop_a" --split sample
expect "a --root that is a symlink loop, reproduction" 1 "loop_a" \
    "$bin/r4d-reproduce" kitti --root "$work/loop_a" --train-split sample --eval-split sample --out "$work/out" --quick

fresh_kitti
touch "$work/a_file"
expect "--out is an existing file (refused before training)" 2 "--out: '.*a_file' exists and is not a folder" \
    "$bin/r4d-reproduce" kitti --root "$work/kitti" --train-split sample --eval-split sample --out "$work/a_file" --quick
expect "--out is an existing file, r4d-kitti splits" 2 "--out: '.*a_file' exists and is not a folder" \
    "$bin/r4d-kitti" splits --root "$work/kitti" --split sample --out "$work/a_file"
expect "--out is an existing file, r4d-sim" 2 "--out: '.*a_file' exists and is not a folder" \
    "$bin/r4d-sim" --out "$work/a_file" --frames 2 --seed 1 --lighting day --size 64x32

# A small world, then broken descriptions of it.
"$bin/r4d-sim" --out "$work/world" --frames 12 --seed 3 --lighting day --size 64x32 2> /dev/null
cp "$work/world/world.json" "$work/world.json.good"
sed -i 's/"seed": 3/"seed": "one"/' "$work/world/world.json"
expect "world.json: a seed that is not a number" 1 "world.json: bad world description" \
    "$bin/r4d-reproduce" sim --root "$work/world" --table main --out "$work/out" --quick
expect "world.json: evaluate-ground names the file" 1 "world.json: bad world description" "$bin/r4d-sim" evaluate-ground "$work/world"
grep -v '"frames"' "$work/world.json.good" > "$work/world/world.json"
expect "world.json: a missing key" 1 "world.json: bad world description" \
    "$bin/r4d-reproduce" sim --root "$work/world" --table main --out "$work/out" --quick
cp "$work/world.json.good" "$work/world/world.json"

# A rerun killed midway leaves no completion marker: readers refuse the mixed folder.
"$bin/r4d-sim" --out "$work/world" --frames 4000 --seed 4 --lighting day --size 64x32 2> /dev/null &
writer=$!
sleep 1
expect "a second writer into the same folder" 1 "another process is writing a world into this folder" \
    "$bin/r4d-sim" --out "$work/world" --frames 12 --seed 5 --lighting day --size 64x32
kill -9 $writer 2> /dev/null
wait $writer 2> /dev/null
[ ! -e "$work/world/world.json" ] || { echo "FAIL the killed rerun left the old world.json"; failures=$((failures + 1)); }
expect "a world whose writer was killed" 1 "incomplete synthetic world" \
    "$bin/r4d-reproduce" sim --root "$work/world" --table main --out "$work/out" --quick

# Argument vectors: usage errors exit 2 with one line that ends with a pointer to a --help.
expect "r4d-reproduce: no command" 2 "missing command" "$bin/r4d-reproduce"
expect "r4d-reproduce: unknown flag" 2 "unknown argument '--nope'" "$bin/r4d-reproduce" demo --nope
expect "r4d-reproduce: a flag without its value" 2 "--out needs a value" "$bin/r4d-reproduce" sim --out
expect "r4d-reproduce: unknown scale" 2 "--scale is quick, standard or full" "$bin/r4d-reproduce" sim --root "$work/world" --table main --out "$work/out" --scale huge
expect "r4d-reproduce: a dropout that is not a number" 2 "--reference-dropout needs a number, got 'half'" "$bin/r4d-reproduce" sim --root "$work/world" --table main --out "$work/out" --reference-dropout half
expect "r4d-reproduce: a dropout of 1" 2 "--reference-dropout must lie in \\[0, 1\\)" "$bin/r4d-reproduce" sim --root "$work/world" --table main --out "$work/out" --reference-dropout 1
expect "r4d-sim: a frame count that is not a number" 2 "--frames needs an integer, got 'many'" "$bin/r4d-sim" --out "$work/w2" --frames many --seed 1 --lighting day
expect "r4d-kitti: unknown command" 2 "unknown command 'statz'" "$bin/r4d-kitti" statz

# The r4d command: model files that are not models, numbers out of range, a model that needs images.
expect "r4d: no command" 2 "missing command" "$bin/r4d"
expect "r4d: a flag of another command" 2 "unknown argument '--draw' for train" "$bin/r4d" train --draw x
expect "r4d: a cutoff that is not a number" 2 "--cutoff needs a number" \
    "$bin/r4d" train --root "$src/data/kitti_sample" --split sample --model geometry --out "$work/m.safetensors" --cutoff far
expect "r4d: no such model file or name" 1 "--model nope.safetensors: not found" \
    "$bin/r4d" evaluate --model nope.safetensors --root "$src/data/kitti_sample" --split sample
printf 'not a model' > "$work/garbage.safetensors"
expect "r4d: a model file that is not safetensors" 1 "garbage.safetensors" \
    "$bin/r4d" evaluate --model "$work/garbage.safetensors" --root "$src/data/kitti_sample" --split sample
expect "r4d: an image model on a root without images" 1 "has no image in image_2/" \
    "$bin/r4d" train --root "$src/data/kitti_sample" --split sample --model zhu --out "$work/zhu.safetensors" --epochs 1
# The bundled model with its parity sample cut short: a clear error, not a crash or a silent load.
/usr/bin/python3 - "$src/tools/torch" "$src/models/kitti-geometry.safetensors" "$work/bad_sample.safetensors" <<'PY'
import sys
sys.path.insert(0, sys.argv[1])
import r4d_mirror as m
tensors, meta = m.read_safetensors(sys.argv[2])
meta["r4d.sample"] = meta["r4d.sample"][: len(meta["r4d.sample"]) // 2]
m.write_safetensors(sys.argv[3], tensors, meta)
PY
expect "r4d: a model file whose parity sample is cut short" 1 "r4d.sample: malformed parity sample" \
    "$bin/r4d" evaluate --model "$work/bad_sample.safetensors" --root "$src/data/kitti_sample" --split sample

# The one parser (apps/common/args.hpp), in every command: a flag twice, an integer that is not
# one, a number out of its range, and --help and --version (exit 0, on stdout).
expect "r4d: a flag given twice" 2 "--split given twice \(r4d train --help\)" \
    "$bin/r4d" train --root "$src/data/kitti_sample" --split sample --split sample --model geometry --out "$work/m.safetensors"
expect "r4d: --epochs 2.9" 2 "--epochs needs an integer, got '2.9' \(r4d train --help\)" \
    "$bin/r4d" train --root "$src/data/kitti_sample" --split sample --model geometry --out "$work/m.safetensors" --epochs 2.9
expect "r4d: --epochs 0" 2 "--epochs must lie in \[1, 100000\], got 0" \
    "$bin/r4d" train --root "$src/data/kitti_sample" --split sample --model geometry --out "$work/m.safetensors" --epochs 0
expect "r4d: --seed 1.5" 2 "--seed needs an integer, got '1.5'" \
    "$bin/r4d" train --root "$src/data/kitti_sample" --split sample --model geometry --out "$work/m.safetensors" --seed 1.5
expect "r4d: a missing required flag" 2 "evaluate needs --split \(r4d evaluate --help\)" \
    "$bin/r4d" evaluate --model geometry --root "$src/data/kitti_sample"
expect "r4d-reproduce: a flag given twice" 2 "--out given twice \(r4d-reproduce sim --help\)" \
    "$bin/r4d-reproduce" sim --root "$work/world" --table main --out "$work/out" --out "$work/out"
expect "r4d-reproduce: a switch given twice" 2 "--quick given twice" "$bin/r4d-reproduce" demo --quick --quick
expect "r4d-reproduce: a box noise out of range" 2 "--box-noise must lie in \[0, 0.5\], got 2" \
    "$bin/r4d-reproduce" sim --root "$work/world" --table main --out "$work/out" --box-noise 2
expect "r4d-reproduce: an unknown table" 2 "--table has an unknown item 'mian'" \
    "$bin/r4d-reproduce" sim --root "$work/world" --table main,mian --out "$work/out"
expect "r4d-sim: a flag given twice" 2 "--seed given twice" "$bin/r4d-sim" --out "$work/w2" --frames 2 --seed 1 --seed 2 --lighting day
expect "r4d-sim: --frames 2.9" 2 "--frames needs an integer, got '2.9'" "$bin/r4d-sim" --out "$work/w2" --frames 2.9 --seed 1 --lighting day
expect "r4d-sim: a missing required flag" 2 "r4d-sim needs --lighting \(r4d-sim --help\)" "$bin/r4d-sim" --out "$work/w2" --frames 2 --seed 1
expect "r4d-kitti: a flag given twice" 2 "--root given twice \(r4d-kitti stats --help\)" \
    "$bin/r4d-kitti" stats --root "$work/kitti" --root "$work/kitti" --split sample
expect "r4d-kitti: --folds 2.9" 2 "--folds needs an integer, got '2.9'" \
    "$bin/r4d-kitti" splits --root "$work/kitti" --split sample --out "$work/folds" --folds 2.9
expect "r4d-kitti: a cutoff of 0" 2 "--cutoff must be > 0, got 0" "$bin/r4d-kitti" stats --root "$work/kitti" --split sample --cutoff 0

# ---- issue 30: nothing lost, nothing silently wrong ---------------------------------------------
# unchanged NAME DIR DIGEST: DIR's files are as they were (DIGEST from digest DIR before the case).
digest() { (cd "$1" && find . -type f ! -name '.r4d-write-check' -print0 | sort -z | xargs -0 md5sum | md5sum); }
unchanged() {
    if [ "$(digest "$2")" = "$3" ]; then echo "ok   $1: unchanged"; else
        echo "FAIL $1: changed"; failures=$((failures + 1)); fi
}
# far_cars N FILE: N far Car lines (targets under the pseudo long-range rule) written to FILE.
far_cars() { awk -v n="$1" 'BEGIN { for (i = 0; i < n; ++i) printf "Car 0.00 0 0.0 %d.00 180.00 %d.00 200.00 1.5 1.6 3.9 0.0 1.5 %d.00 0.0\n", 10 + i % 1200, 30 + i % 1200, 45 + i % 50 }' > "$2"; }

# Limits (docs/reliability.md, "Limits"): refused when read, before buffers grow.
fresh_kitti
far_cars 20000 "$work/kitti/label_2/000001.txt"
expect "a label file of 20000 objects" 1 "000001.txt: 20000 lines: over the limit of 10000 objects per file" \
    "$bin/r4d" evaluate --model kitti-geometry --root "$work/kitti" --split sample
fresh_kitti
far_cars 1500 "$work/kitti/label_2/000001.txt"
expect "a frame of 1500 targets" 1 "frame '000001': 1500 targets: over the limit of 1000 per frame" \
    "$bin/r4d" evaluate --model kitti-geometry --root "$work/kitti" --split sample
fresh_kitti
mkdir -p "$work/boxes" && for id in $(cat "$work/kitti/ImageSets/sample.txt"); do : > "$work/boxes/$id.txt"; done
far_cars 20000 "$work/boxes/000001.txt"
expect "a detection file of 20000 boxes" 1 "000001.txt: 20000 lines: over the limit of 10000 objects per file" \
    "$bin/r4d" predict --model kitti-geometry --root "$work/kitti" --split sample --out "$work/pred" --targets "$work/boxes"
# Memory that runs out within the limits: one line and exit 1, not an abort (a double free in
# Eigen's resize while the exception unwound). 900 targets and 60 references a frame (within the
# limits; a batch of 8 such frames needs far more than the limit below).
fresh_kitti
for f in "$work"/kitti/label_2/*.txt; do far_cars 900 "$f"; awk 'BEGIN { for (i = 0; i < 60; ++i) printf "Car 0.00 0 0.0 %d.00 170.00 %d.00 230.00 1.5 1.6 3.9 0.0 1.5 %d.00 0.0\n", 5 + 20 * i, 40 + 20 * i, 8 + i % 30 }' >> "$f"; done
expect_oom() {  # expect_oom NAME COMMAND...: under a small address space
    local name=$1
    shift
    (ulimit -v "$oom_kb"; timeout 60 "$@") > /dev/null 2> "$work/stderr.txt" < /dev/null
    local got=$?
    # The progress lines of predict and train come first; the error is the last line.
    if [ "$got" = 1 ] && [ "$(tail -n 1 "$work/stderr.txt")" = "r4d: out of memory" ]; then
        echo "ok   $name: exit 1: $(tail -n 1 "$work/stderr.txt")"
    else
        echo "FAIL $name: expected exit 1 and 'r4d: out of memory' last, got exit $got:"
        sed 's/^/       /' "$work/stderr.txt" | head -n 5
        failures=$((failures + 1))
    fi
}
oom_kb=900000  # KB: the binaries start in it, such a batch does not fit
expect_oom "evaluate out of memory" "$bin/r4d" evaluate --model kitti-geometry --root "$work/kitti" --split sample
expect_oom "predict out of memory" "$bin/r4d" predict --model kitti-geometry --root "$work/kitti" --split sample --out "$work/pred"
expect_oom "train out of memory" "$bin/r4d" train --model geometry --root "$work/kitti" --split sample --out "$work/oom.safetensors" --epochs 1

# Outputs never land on inputs: refused before anything is written, the root unchanged.
fresh_kitti
before=$(digest "$work/kitti")
for sub in label_2 calib ImageSets; do
    expect "predict --out into $sub" 2 "--out: '.*kitti/$sub' is '.*kitti/$sub', which this command reads" \
        "$bin/r4d" predict --model kitti-geometry --root "$work/kitti" --split sample --out "$work/kitti/$sub"
done
expect "predict --out is the root" 2 "--out: '.*kitti' contains '.*kitti/label_2', which this command reads \(r4d predict --help\)" \
    "$bin/r4d" predict --model kitti-geometry --root "$work/kitti" --split sample --out "$work/kitti"
expect "predict --draw inside label_2" 2 "--draw: '.*label_2/pictures' lies inside '.*kitti/label_2'" \
    "$bin/r4d" predict --model kitti-geometry --root "$work/kitti" --split sample --out "$work/pred" --draw "$work/kitti/label_2/pictures"
ln -sfn "$work/kitti/calib" "$work/calib_link"
expect "evaluate --out through a symbolic link to calib" 2 "--out: '.*calib_link' is '.*kitti/calib'" \
    "$bin/r4d" evaluate --model kitti-geometry --root "$work/kitti" --split sample --out "$work/calib_link"
expect "predict --out into the detections" 2 "--out: '.*boxes' is '.*boxes', which this command reads" \
    "$bin/r4d" predict --model kitti-geometry --root "$work/kitti" --split sample --out "$work/boxes" --targets "$work/boxes"
expect "train --out inside label_2" 2 "--out: '.*label_2/m.safetensors' lies inside '.*kitti/label_2'" \
    "$bin/r4d" train --model geometry --root "$work/kitti" --split sample --out "$work/kitti/label_2/m.safetensors"
expect "r4d-kitti splits --out into ImageSets" 2 "--out: '.*kitti/ImageSets' is '.*kitti/ImageSets'" \
    "$bin/r4d-kitti" splits --root "$work/kitti" --split sample --out "$work/kitti/ImageSets"
expect "r4d-reproduce kitti --out into label_2" 2 "--out: '.*kitti/label_2' is '.*kitti/label_2'" \
    "$bin/r4d-reproduce" kitti --root "$work/kitti" --train-split sample --eval-split sample --out "$work/kitti/label_2" --quick
expect "r4d-sim --out over a KITTI root" 1 "kitti: the folder holds files and is not an r4d world" \
    "$bin/r4d-sim" --out "$work/kitti" --frames 2 --seed 1 --lighting day --size 64x32
unchanged "the KITTI root after every refused output" "$work/kitti" "$before"

# Every output path proven before work: no training runs, no state is left behind.
mkdir -p "$work/a_folder"
expect "train --out is a folder" 2 "--out: '.*a_folder' is a folder, not a file \(r4d train --help\)" \
    "$bin/r4d" train --model geometry --root "$work/kitti" --split sample --out "$work/a_folder"
expect "train --out ends in /" 2 "--out: '.*new/' names a folder, not a file" \
    "$bin/r4d" train --model geometry --root "$work/kitti" --split sample --out "$work/new/"
expect "train --out ''" 2 "--out needs a path, got ''" \
    "$bin/r4d" train --model geometry --root "$work/kitti" --split sample --out ""
mkdir -p "$work/m2.safetensors.state"
expect "train --out whose .state is a folder" 2 "--out: '.*m2.safetensors.state' is a folder" \
    "$bin/r4d" train --model geometry --root "$work/kitti" --split sample --out "$work/m2.safetensors"
if [ -e "$work/new" ] || [ -n "$(find "$work" -maxdepth 1 -name '*.state' -type f)" ]; then
    echo "FAIL a refused train left files"; failures=$((failures + 1)); fi

# One run per output: a second train on a live run's --out is refused, naming the live process;
# the live run's state is untouched.
"$bin/r4d" train --model geometry --root "$work/kitti" --split sample --out "$work/live.safetensors" --epochs 100000 \
    > /dev/null 2>&1 &
live=$!
for _ in $(seq 100); do [ -s "$work/live.safetensors.state.lock" ] && [ -e "$work/live.safetensors.state" ] && break; sleep 0.2; done
expect "a second train on a live run's --out" 1 "another training run is using this training state, process $live" \
    "$bin/r4d" train --model geometry --root "$work/kitti" --split sample --out "$work/live.safetensors" --seed 2
[ -e "$work/live.safetensors.state" ] || { echo "FAIL the second run removed the live run's state"; failures=$((failures + 1)); }
kill $live 2> /dev/null
wait $live 2> /dev/null

# Training that does what it says: notes on stderr, exit 0.
expect_note() {  # expect_note NAME PATTERN COMMAND...: exit 0 and a stderr line matching PATTERN
    local name=$1 pattern=$2
    shift 2
    (timeout 120 "$@") > /dev/null 2> "$work/stderr.txt" < /dev/null
    local got=$?
    if [ "$got" = 0 ] && grep -Eq -- "$pattern" "$work/stderr.txt"; then
        echo "ok   $name: $(grep -E -- "$pattern" "$work/stderr.txt" | head -n 1)"
    else
        echo "FAIL $name: expected exit 0 and /$pattern/ on stderr, got exit $got:"
        sed 's/^/       /' "$work/stderr.txt" | tail -n 5
        failures=$((failures + 1))
    fi
}
fresh_kitti
head -n 10 "$work/kitti/ImageSets/sample.txt" > "$work/kitti/ImageSets/first.txt"
tail -n +11 "$work/kitti/ImageSets/sample.txt" > "$work/kitti/ImageSets/second.txt"
expect_note "a short run's warm-up" "warm-up of 100 iterations shortened to [0-9]+, half of this run's [0-9]+" \
    "$bin/r4d" train --model geometry --root "$work/kitti" --split sample --out "$work/short.safetensors" --epochs 3
expect_note "--val-split keeps the best epoch" "saved epoch [0-9]+ of 4, the best on the validation split" \
    "$bin/r4d" train --model geometry --root "$work/kitti" --split sample --val-split sample --out "$work/best.safetensors" --epochs 4
expect_note "a calibration split of few targets" "has [0-9]+ targets \(under 30\): its factor is a rough one" \
    "$bin/r4d" train --model geometry-laplace --root "$work/kitti" --split first --calibration-split second --out "$work/cal.safetensors" --epochs 2
expect "a calibration split that is the training split" 1 "calibration split sample: frame [0-9]+ is in the training split 'sample'" \
    "$bin/r4d" train --model geometry-laplace --root "$work/kitti" --split sample --calibration-split sample --out "$work/cal.safetensors" --epochs 2

# expect_reply NAME PATTERN COMMAND...: exit 0, nothing on stderr, stdout's first line matches PATTERN.
expect_reply() {
    local name=$1 pattern=$2
    shift 2
    (timeout 20 "$@") > "$work/stdout.txt" 2> "$work/stderr.txt" < /dev/null
    local got=$?
    if [ "$got" = 0 ] && [ ! -s "$work/stderr.txt" ] && head -n 1 "$work/stdout.txt" | grep -Eq -- "$pattern"; then
        echo "ok   $name: $(head -n 1 "$work/stdout.txt")"
    else
        echo "FAIL $name: expected exit 0 and /$pattern/, got exit $got: $(head -n 2 "$work/stdout.txt" "$work/stderr.txt")"
        failures=$((failures + 1))
    fi
}
for tool in r4d r4d-sim r4d-kitti r4d-reproduce; do
    expect_reply "$tool --help" "^usage: $tool" "$bin/$tool" --help
    expect_reply "$tool -h" "^usage: $tool" "$bin/$tool" -h
    expect_reply "$tool --version" "^$tool [0-9]+\.[0-9]+\.[0-9]+$" "$bin/$tool" --version
done
expect_reply "r4d train --help" "^usage: r4d train --root DIR --split S" "$bin/r4d" train --help
expect_reply "r4d predict -h" "^usage: r4d predict" "$bin/r4d" predict -h
expect_reply "r4d-reproduce sim --help" "^usage: r4d-reproduce sim" "$bin/r4d-reproduce" sim --help
expect_reply "r4d-kitti splits --help" "^usage: r4d-kitti splits" "$bin/r4d-kitti" splits --help
expect_reply "r4d-sim evaluate-ground --help" "^usage: r4d-sim evaluate-ground DIR" "$bin/r4d-sim" evaluate-ground --help

if [ $failures -gt 0 ]; then
    echo "$failures case(s) failed"
    exit 1
fi
echo "every hostile input ended with its exit status and one line"
