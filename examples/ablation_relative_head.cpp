// ablation_relative_head: with and without the relative head, geometry only, on a small synthetic
// world, printing the comparison.
//
//   ablation_relative_head [DIR]   DIR: where the world goes (default: under the temporary directory)
//
// The compositions differ only in their heads: the absolute head alone; the absolute head with
// the relative head beside it (r4d::models::GeometryR4D: the relative head, d_target - d_ref per
// pair, only adds its loss in training); and the relative head first (the paper's R4D-Relative:
// the distance is the fused d_ref + relative, the absolute head supervises). Each trains with
// the same recipe and the same seeds (ablation.hpp).
#include <r4d/estimator.hpp>

#include "ablation.hpp"

#include <cstdio>
#include <exception>
#include <filesystem>

// GeometryR4D's parts with other heads (heads<...>: the first head predicts, the others supervise).
template <class... Heads>
using Geometry = r4d::Estimator<r4d::backbone::None, r4d::nodes<r4d::BoxEmbedding<64>>,
                                r4d::edges<r4d::SharedReference, r4d::GeoRatio<64>>, r4d::fusion::Attention<2, 64>,
                                r4d::heads<Heads...>>;
using Absolute = r4d::BasicAbsoluteHead<128>;
using Relative = r4d::BasicRelativeHead<128>;

int main(int argc, char** argv) try {
    namespace fs = std::filesystem;
    const fs::path dir = argc > 1 ? fs::path(argv[1]) : fs::temp_directory_path() / "r4d-example-ablation-relative-head";
    const ablation::World w = ablation::world(dir);
    ablation::print("With and without the relative head (geometry only)",
                    {ablation::run<Geometry<Absolute>>("absolute head only", w),
                     ablation::run<Geometry<Absolute, Relative>>("absolute + relative (R4D)", w),
                     ablation::run<Geometry<Relative, Absolute>>("relative predicts (R4D-Relative)", w)});
    return 0;
} catch (const std::exception& e) {
    std::fprintf(stderr, "ablation_relative_head: %s\n", e.what());
    return 1;
}
