// ablation_fusion: mean against attention fusion (the paper's R4D-NA against R4D), geometry only,
// on a small synthetic world, printing the comparison.
//
//   ablation_fusion [DIR]     DIR: where the world goes (default: under the temporary directory)
//
// Both compositions are r4d::models' geometry models and differ in one part, the fusion over a
// target's references: fusion::Mean weighs every reference alike, fusion::Attention<2, 64> learns
// the weights. Each trains with the same recipe and the same seeds (ablation.hpp).
#include "ablation.hpp"

#include <cstdio>
#include <exception>
#include <filesystem>

int main(int argc, char** argv) try {
    namespace fs = std::filesystem;
    const fs::path dir = argc > 1 ? fs::path(argv[1]) : fs::temp_directory_path() / "r4d-example-ablation-fusion";
    const ablation::World w = ablation::world(dir);
    ablation::print("Mean against attention fusion (geometry only)",
                    {ablation::run<r4d::models::GeometryR4DNA>("R4D-NA (fusion::Mean)", w),
                     ablation::run<r4d::models::GeometryR4D>("R4D (fusion::Attention<2, 64>)", w)});
    return 0;
} catch (const std::exception& e) {
    std::fprintf(stderr, "ablation_fusion: %s\n", e.what());
    return 1;
}
