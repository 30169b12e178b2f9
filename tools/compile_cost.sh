#!/usr/bin/env bash
# What a consumer's translation unit costs to compile: CPU seconds and peak memory of g++ at the
# flags an r4d::r4d + r4d::native consumer gets (-std=c++20 -O3 -march=native, oneDNN's define
# where Debian's libdnnl-dev is installed), for
#   estimator     #include <r4d/estimator.hpp> and an empty main
#   predict       the same plus models::GeometryR4D's predict (one named composition)
#   consumer      tests/consumer/main.cpp (train, save, load, predict)
# usage: tools/compile_cost.sh [repeats, default 1]   (docs/estimator.md, "Compile time")
set -euo pipefail
cd "$(dirname "$0")/.."
repeats=${1:-1}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
flags=(-std=c++20 -O3 -march=native -Iinclude -I/usr/include/eigen3)
[ -f /usr/include/dnnl.hpp ] && flags+=(-DR4D_HAVE_ONEDNN)
printf '#include <r4d/estimator.hpp>\nint main() {}\n' >"$work/estimator.cpp"
printf '#include <r4d/estimator.hpp>\n#include <r4d/models.hpp>\nint main(int argc, char**) {\n    r4d::models::GeometryR4D est;\n    r4d::Frame f;\n    return argc > 5 ? static_cast<int>(est.predict(f).size()) : 0;\n}\n' >"$work/predict.cpp"
cp tests/consumer/main.cpp "$work/consumer.cpp"
printf '%-10s %12s %14s\n' "unit" "CPU seconds" "peak memory"
for unit in estimator predict consumer; do
    for ((r = 0; r < repeats; ++r)); do
        /usr/bin/time -f '%U %S %M' -o "$work/time" g++ "${flags[@]}" -c "$work/$unit.cpp" -o "$work/$unit.o"
        read -r user sys kb <"$work/time"
        printf '%-10s %12.1f %11d MB\n' "$unit" "$(awk -v u="$user" -v s="$sys" 'BEGIN { print u + s }')" $((kb / 1024))
    done
done
