#!/usr/bin/env bash
# What a consumer's translation unit costs to compile: CPU seconds and peak memory of g++ at the
# flags an r4d::r4d + r4d::native consumer gets (-std=c++20 -O3 -march=native, oneDNN's define
# where Debian's libdnnl-dev is installed), for
#   estimator     #include <r4d/estimator.hpp> and an empty main
#   predict       the same plus models::GeometryR4D's predict (one named composition)
#   predict-ext   predict with R4D_EXTERN_MODELS: the compositions' members declared, compiled
#                 in another unit (models.hpp, "compiled once")
#   instances     r4d/models/instantiate.hpp: that other unit, once per program (all seven)
#   consumer      tests/consumer/main.cpp (train, save, load, predict)
# With --parts instead: where estimator's time goes, as a chain of units that each include one
# more part of r4d/estimator.hpp than the one before (the external libraries first).
# usage: tools/compile_cost.sh [repeats, default 1] | --parts   (docs/estimator.md, "Compile time")
set -euo pipefail
cd "$(dirname "$0")/.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
flags=(-std=c++20 -O3 -march=native -Iinclude -I/usr/include/eigen3)
[ -f /usr/include/dnnl.hpp ] && flags+=(-DR4D_HAVE_ONEDNN)
cpu_seconds() {  # unit.cpp -> "CPU-seconds peak-MB"
    /usr/bin/time -f '%U %S %M' -o "$work/time" g++ "${flags[@]}" -c "$1" -o "$work/unit.o"
    awk '{ printf "%12.1f %11d MB", $1 + $2, $3 / 1024 }' "$work/time"
}

if [ "${1:-}" = --parts ]; then
    parts=("Eigen/Dense nlohmann/json.hpp xtensor/xtensor.hpp png.h" r4d/backbone/none.hpp
           r4d/backbone/resnet.hpp r4d/core.hpp r4d/estimator/estimator.hpp r4d/features/geometry.hpp
           "r4d/features/reference_embedding.hpp r4d/features/roi_embedding.hpp" r4d/fusion/fusion.hpp
           r4d/heads/heads.hpp)
    [ -f /usr/include/dnnl.hpp ] && parts[0]+=" dnnl.hpp"
    printf '%-64s %12s %14s\n' "+ part (cumulative)" "CPU seconds" "peak memory"
    : >"$work/chain.cpp"
    for part in "${parts[@]}"; do
        for h in $part; do echo "#include <$h>" >>"$work/chain.cpp"; done
        { cat "$work/chain.cpp"; echo 'int main() {}'; } >"$work/unit.cpp"
        printf '%-64s %s\n' "+ $part" "$(cpu_seconds "$work/unit.cpp")"
    done
    exit 0
fi
repeats=${1:-1}
printf '#include <r4d/estimator.hpp>\nint main() {}\n' >"$work/estimator.cpp"
printf '#include <r4d/estimator.hpp>\n#include <r4d/models.hpp>\nint main(int argc, char**) {\n    r4d::models::GeometryR4D est;\n    r4d::Frame f;\n    return argc > 5 ? static_cast<int>(est.predict(f).size()) : 0;\n}\n' >"$work/predict.cpp"
{ echo '#define R4D_EXTERN_MODELS'; cat "$work/predict.cpp"; } >"$work/predict-ext.cpp"
printf '#include <r4d/models/instantiate.hpp>\n' >"$work/instances.cpp"
cp tests/consumer/main.cpp "$work/consumer.cpp"
printf '%-12s %12s %14s\n' "unit" "CPU seconds" "peak memory"
for unit in estimator predict predict-ext instances consumer; do
    for ((r = 0; r < repeats; ++r)); do
        printf '%-12s %s\n' "$unit" "$(cpu_seconds "$work/$unit.cpp")"
    done
done
