// The streaming kernel behind nn::Linear for few rows (nn/linear.hpp) against Eigen's product,
// on shapes with every remainder (rows % 4, outputs % 4, columns % 16, a partial column block).
#include <doctest/doctest.h>

#include <r4d/nn/linear.hpp>

using namespace r4d;

TEST_CASE("nn::Linear's small-row kernel equals Eigen's product") {
    for (Eigen::Index n : {1, 2, 3, 4, 5, 9, 64})
        for (Eigen::Index in : {1, 15, 16, 17, 513, 1100})
            for (Eigen::Index out : {1, 3, 4, 6}) {
                CAPTURE(n);
                CAPTURE(in);
                CAPTURE(out);
                const Matrix x = Matrix::Random(n, in), w = Matrix::Random(out, in);
                Matrix y;
                nn::detail::small_rows_product(x, w, y);
                const Matrix want = x * w.transpose();
                REQUIRE(y.rows() == n);
                REQUIRE(y.cols() == out);
                CHECK((y - want).cwiseAbs().maxCoeff() <= 1e-4f * std::max(1.0f, want.cwiseAbs().maxCoeff()));
            }
    // Linear::forward takes the kernel at <= stream_rows rows and Eigen above: the same numbers.
    Rng rng(1);
    nn::Linear fc(40, 7, rng);
    const Matrix x = Matrix::Random(nn::detail::stream_rows + 1, 40);
    const Matrix all = fc.forward(x);
    const Matrix some = fc.forward(Matrix(x.topRows(3)));
    CHECK((all.topRows(3) - some).cwiseAbs().maxCoeff() < 1e-5f);
}
