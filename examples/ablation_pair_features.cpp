// ablation_pair_features: the paper's geo-distance pair features against the ratio pairs that
// r4d's geometry models use, geometry only (no images), on a small synthetic world, printing the
// comparison.
//
//   ablation_pair_features [DIR]   DIR: where the world goes (default: under the temporary directory)
//
// The two compositions differ in one part, the pair feature between a target and a reference:
// GeoDistance<64> is the paper's geo-distance embedding (the boxes' offsets and sizes, their
// relative scale and the reference's distance), GeoRatio<64> the same cues as ratios, logs and
// camera angles (r4d::models::GeometryR4D). Each trains with the same recipe and the same seeds
// (ablation.hpp).
#include <r4d/estimator.hpp>

#include "ablation.hpp"

#include <cstdio>
#include <exception>
#include <filesystem>

// GeometryR4D with the paper's pair features in place of the ratio pairs.
using PaperPairs = r4d::Estimator<r4d::backbone::None, r4d::nodes<r4d::BoxEmbedding<64>>,
                                  r4d::edges<r4d::SharedReference, r4d::GeoDistance<64>>, r4d::fusion::Attention<2, 64>,
                                  r4d::models::Heads>;

int main(int argc, char** argv) try {
    namespace fs = std::filesystem;
    const fs::path dir = argc > 1 ? fs::path(argv[1]) : fs::temp_directory_path() / "r4d-example-ablation-pair-features";
    const ablation::World w = ablation::world(dir);
    ablation::print("Geo-distance against ratio pair features (geometry only)",
                    {ablation::run<PaperPairs>("geo-distance pairs (GeoDistance)", w),
                     ablation::run<r4d::models::GeometryR4D>("ratio pairs (GeoRatio)", w)});
    return 0;
} catch (const std::exception& e) {
    std::fprintf(stderr, "ablation_pair_features: %s\n", e.what());
    return 1;
}
