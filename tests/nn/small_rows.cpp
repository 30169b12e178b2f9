// nn::detail::small_rows_product (the weight-streaming product of Linear::forward for few rows)
// and Linear::forward against a plain double-precision x w^T + b, on row counts 1..70 (both sides
// of detail::stream_rows) and widths that leave every kind of remainder: in not a multiple of the
// SIMD width, out not a multiple of the output tiles (8 and 6), in longer than a column block.
//
// Tolerance: |y - y_ref| <= 2e-6 * sum_k |x_ik w_ok| (+ |b_o|) per entry. Float rounding of the
// sums stays well below it (worst seen: 1.5e-7 with AVX-512 and AVX2, 2.8e-7 in the scalar
// fallback), while one lost or doubled term (~ 1/in of that scale, in <= 70001 below) is >= 7x above.
#include <doctest/doctest.h>

#include "r4d/core/eigen.hpp"

#include "r4d/nn.hpp"
#include "test_nn_util.hpp"

using r4d::Matrix;
using r4d::test::sample;
namespace nn = r4d::nn;

namespace {

constexpr double kTolerance = 2e-6;

// The largest |y - y_ref| / scale over all entries, y_ref and scale in double.
double worst_error(const Matrix& x, const Matrix& w, const Matrix* bias, const Matrix& y) {
    REQUIRE(y.rows() == x.rows());
    REQUIRE(y.cols() == w.rows());
    const Eigen::MatrixXd xd = x.cast<double>(), wd = w.cast<double>();
    Eigen::MatrixXd ref = xd * wd.transpose(), scale = xd.cwiseAbs() * wd.cwiseAbs().transpose();
    if (bias) {
        ref.rowwise() += bias->row(0).cast<double>();
        scale.rowwise() += bias->row(0).cast<double>().cwiseAbs();
    }
    double worst = 0;
    for (Eigen::Index i = 0; i < ref.rows(); ++i)
        for (Eigen::Index o = 0; o < ref.cols(); ++o)
            worst = std::max(worst, std::abs(double(y(i, o)) - ref(i, o)) / std::max(scale(i, o), 1e-30));
    return worst;
}

void check_product(Eigen::Index n, Eigen::Index in, Eigen::Index out, std::uint64_t seed) {
    const Matrix x = sample(n, in, seed), w = sample(out, in, seed + 1);
    Matrix y = Matrix::Constant(3, 2, 7.0f);  // wrong shape and contents: must be overwritten
    nn::detail::small_rows_product(x, w, y);
    const double err = worst_error(x, w, nullptr, y);
    CHECK_MESSAGE(err <= kTolerance, "n=", n, " in=", in, " out=", out, " relative error ", err);
}

}  // namespace

TEST_CASE("small_rows_product matches a double-precision reference for 1..70 rows") {
    for (Eigen::Index n = 1; n <= 70; ++n) {
        check_product(n, 37, 27, std::uint64_t(n));
        check_product(n, 3001, 13, std::uint64_t(100 + n));  // several column blocks from n = 22 on
    }
}

TEST_CASE("small_rows_product: widths around the SIMD width and the output tiles") {
    for (Eigen::Index in : {1, 2, 15, 16, 17, 31, 33, 1023, 1025})
        for (Eigen::Index out : {1, 3, 5, 6, 7, 8, 9, 25})
            for (Eigen::Index n : {1, 3, 4, 5, 9}) check_product(n, in, out, std::uint64_t(in * 1000 + out * 10 + n));
}

TEST_CASE("small_rows_product: one and two rows over more columns than one block") {
    check_product(1, 70001, 9, 7);  // a single row takes blocks of 65536 columns
    check_product(2, 40003, 11, 8);
}

TEST_CASE("small_rows_product of zero rows is an empty [0 x out] matrix") {
    Matrix y = Matrix::Ones(2, 2);
    nn::detail::small_rows_product(Matrix(0, 5), sample(4, 5, 1), y);
    CHECK(y.rows() == 0);
    CHECK(y.cols() == 4);
}

TEST_CASE("Linear::forward matches x W^T + b on both sides of stream_rows") {
    r4d::Rng rng(3);
    nn::Linear with_bias(613, 29, rng), no_bias(613, 29, rng, false);
    for (Eigen::Index n = 1; n <= 70; ++n) {
        const Matrix x = sample(n, 613, std::uint64_t(200 + n));
        const double e1 = worst_error(x, with_bias.weight.value, &with_bias.bias.value, with_bias.forward(x));
        const double e2 = worst_error(x, no_bias.weight.value, nullptr, no_bias.forward(x, nn::Keep::none));
        CHECK_MESSAGE(e1 <= kTolerance, "n=", n, " with bias: relative error ", e1);
        CHECK_MESSAGE(e2 <= kTolerance, "n=", n, " without bias: relative error ", e2);
    }
}

#ifdef _OPENMP
TEST_CASE("small_rows_product split over two threads matches the reference") {
    nn::ThreadScope two(2);
    static_assert(nn::detail::parallel_macs <= 240001.0 * 77);
    for (Eigen::Index n : {1, 2, 5}) {
        check_product(n, 240001, 77, std::uint64_t(300 + n));  // 77 outputs: split at 24
        check_product(n, 360001, 48, std::uint64_t(400 + n));  // the smallest output count that splits
        check_product(n, 360001, 47, std::uint64_t(500 + n));  // too few outputs: one thread
        check_product(n, 1000, 77, std::uint64_t(600 + n));    // below parallel_macs: one thread
    }
}
#endif

TEST_CASE("Linear with bf16 weights: close to fp32, refreshed only on request") {
    r4d::Rng rng(9);
    nn::Linear lin(1000, 29, rng);
    const Matrix x = sample(70, 1000, 10);
    const Matrix fp32 = lin.forward(x, nn::Keep::none);
    const nn::Precision p = lin.set_weight_precision(nn::Precision::bf16);
    CHECK(p == (nn::detail::bf16_available() ? nn::Precision::bf16 : nn::Precision::fp32));
    CHECK(lin.weight_precision() == p);
    // bf16 keeps 8 significant bits of x and W (relative rounding <= 2^-9 each), sums in fp32:
    // each entry within 2^-8 of sum_k |x_ik w_ok| (+ |b_o|).
    const double bf16_tolerance = p == nn::Precision::bf16 ? 1.0 / 256 : kTolerance;
    for (Eigen::Index n : {1, 3, 4, 9, 70}) {
        const Matrix xn = x.topRows(n);
        const double err = worst_error(xn, lin.weight.value, &lin.bias.value, lin.forward(xn, nn::Keep::none));
        CHECK_MESSAGE(err <= bf16_tolerance, "n=", n, " relative error ", err);
    }
    if (p == nn::Precision::bf16) CHECK(lin.forward(x, nn::Keep::none) != fp32);  // really another product

    // The copy is made by set_weight_precision: a weight change shows after calling it again.
    lin.weight.value *= 2.0f;
    const Matrix stale = lin.forward(x, nn::Keep::none);
    lin.set_weight_precision(nn::Precision::bf16);
    CHECK(worst_error(x, lin.weight.value, &lin.bias.value, lin.forward(x, nn::Keep::none)) <= bf16_tolerance);
    if (p == nn::Precision::bf16) CHECK(worst_error(x, lin.weight.value, &lin.bias.value, stale) > 4 * bf16_tolerance);

    if (p == nn::Precision::bf16)  // a training forward would pair bf16 outputs with fp32 gradients
        CHECK_THROWS_WITH_AS(lin.forward(x), doctest::Contains("bf16 weights are for inference"), r4d::Error);
    CHECK(lin.set_weight_precision(nn::Precision::fp32) == nn::Precision::fp32);
    CHECK(worst_error(x, lin.weight.value, &lin.bias.value, lin.forward(x, nn::Keep::none)) <= kTolerance);
}
