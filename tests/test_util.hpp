#pragma once
// Shared helpers of r4d's tests: where the repository and the shared KITTI data are; the message
// of an r4d::Error.
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "r4d/core/error.hpp"

namespace r4d::test {

inline std::filesystem::path source_dir() { return R4D_SOURCE_DIR; }

// The full KITTI train-split labels: $R4D_KITTI_DIR, else the CMake cache variable R4D_KITTI_DIR.
inline std::filesystem::path kitti_dir() {
    if (const char* env = std::getenv("R4D_KITTI_DIR"); env && *env) return env;
    return R4D_KITTI_DIR;
}

// The repository's drive-disjoint KITTI folds (tools/kitti_splits/fold_0..4.txt), as paths.
inline std::vector<std::string> kitti_folds() {
    std::vector<std::string> files;
    for (int k = 0; k < 5; ++k)
        files.push_back((source_dir() / "tools" / "kitti_splits" / ("fold_" + std::to_string(k) + ".txt")).string());
    return files;
}

// The message of the r4d::Error that f throws ("" when it throws none).
template <class F>
std::string error_of(F&& f) {
    try {
        f();
    } catch (const r4d::Error& e) {
        return e.what();
    }
    return "";
}

}  // namespace r4d::test
