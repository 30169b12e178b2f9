#!/bin/sh
# Makes docs/images/sim_{day,dawn_dusk,night}.png: frame 000000 of a one-frame world per lighting.
# usage: tools/make_sim_samples.sh [path/to/r4d-sim]   (default: build/release/bin/r4d-sim)
set -eu
cd "$(dirname "$0")/.."
sim=${1:-build/release/bin/r4d-sim}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for lighting in day dawn_dusk night; do
    "$sim" --out "$tmp/$lighting" --frames 1 --seed 1 --lighting "$lighting" --val-fraction 0
    cp "$tmp/$lighting/image_2/000000.png" "docs/images/sim_$lighting.png"
done
ls -l docs/images/sim_*.png
