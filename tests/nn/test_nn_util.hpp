#pragma once
// Helpers of the nn tests: seeded sample matrices and fixture loading.
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "r4d/core/random.hpp"
#include "r4d/core/tensor.hpp"
#include "test_util.hpp"

namespace r4d::test {

inline Matrix sample(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed, double lo = -1.0, double hi = 1.0) {
    Rng rng(seed);
    Matrix m(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.uniform(lo, hi));
    return m;
}

inline nlohmann::json load_nn_fixture(const std::string& name) {
    const auto path = source_dir() / "tests" / "fixtures" / "nn" / name;
    std::ifstream in(path);
    if (!in) throw std::runtime_error("cannot open fixture " + path.string());
    return nlohmann::json::parse(in);
}

// A JSON array of arrays (or a flat array, as one row) as a Matrix.
inline Matrix to_matrix(const nlohmann::json& j) {
    if (!j.empty() && !j[0].is_array()) {
        Matrix m(1, static_cast<Eigen::Index>(j.size()));
        for (std::size_t c = 0; c < j.size(); ++c) m(0, static_cast<Eigen::Index>(c)) = j[c].get<float>();
        return m;
    }
    const auto rows = static_cast<Eigen::Index>(j.size());
    const auto cols = rows ? static_cast<Eigen::Index>(j[0].size()) : 0;
    Matrix m(rows, cols);
    for (Eigen::Index r = 0; r < rows; ++r)
        for (Eigen::Index c = 0; c < cols; ++c) m(r, c) = j[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)].get<float>();
    return m;
}

inline float max_abs_diff(const Matrix& a, const Matrix& b) {
    if (a.rows() != b.rows() || a.cols() != b.cols()) return std::numeric_limits<float>::infinity();
    return (a - b).cwiseAbs().maxCoeff();
}

}  // namespace r4d::test
