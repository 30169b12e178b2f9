#pragma once
// Tensor aliases. Matrices: rows = items, columns = features, row-major, float32 (they feed GEMM).
// Images and feature maps: xtensor, channels-last {N, H, W, C}, float32 (ROIAlign and im2col read
// a pixel's channels contiguously).
#include "r4d/core/eigen.hpp"
#include <xtensor/xtensor.hpp>

#include <cmath>
#include <string>
#include <type_traits>

#include "r4d/core/error.hpp"

namespace r4d {

using Matrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Vector = Eigen::Matrix<float, Eigen::Dynamic, 1>;
using RowVector = Eigen::Matrix<float, 1, Eigen::Dynamic>;
using MatrixMap = Eigen::Map<Matrix>;
using ConstMatrixMap = Eigen::Map<const Matrix>;

using Tensor4 = xt::xtensor<float, 4>;  // {N, H, W, C}
using Image = xt::xtensor<float, 3>;    // {H, W, C}, values in [0, 1]

inline std::string shape_string(Eigen::Index rows, Eigen::Index cols) {
    return "[" + std::to_string(rows) + " x " + std::to_string(cols) + "]";
}

template <class Derived>
std::string shape_of(const Eigen::DenseBase<Derived>& m) {
    return shape_string(m.rows(), m.cols());
}

template <class Derived>
bool all_finite(const Eigen::DenseBase<Derived>& m) {
    // x * 0 is 0 for a finite x and NaN for an infinity or a NaN, so one vectorised sum checks
    // the whole matrix (Eigen's isFinite().all() is a scalar loop: 18 % of the paper head's
    // fusion and heads before this).
    using Scalar = typename Derived::Scalar;
    if constexpr (std::is_floating_point_v<Scalar>)
        return (m.derived().array() * Scalar(0)).sum() == Scalar(0);
    else
        return true;
}

// Throws unless every value is finite: NaN and infinity never travel silently.
template <class Derived>
void require_finite(const Eigen::DenseBase<Derived>& m, std::string_view where) {
    require(all_finite(m), where, "non-finite value in input of shape ", shape_of(m));
}

}  // namespace r4d
