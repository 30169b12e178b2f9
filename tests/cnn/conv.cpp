// Conv2d, BatchNorm2d, MaxPool2d, AdaptiveAvgPool2d: hand-computed values, gradient checks with
// the generic checker, and the eval-mode fold.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>
#include <utility>
#include <vector>

#include <r4d/cnn/batchnorm.hpp>
#include <r4d/cnn/conv2d.hpp>
#include <r4d/cnn/pooling.hpp>
#include <r4d/core/random.hpp>
#include <r4d/nn/gradcheck.hpp>

using namespace r4d;
using cnn::Conv2d;
using cnn::Keep;

namespace {

Tensor4 random_map(std::size_t n, std::size_t h, std::size_t w, std::size_t c, Rng& rng, double scale = 1.0) {
    Tensor4 t({n, h, w, c});
    for (auto& v : t) v = float(rng.normal(0.0, scale));
    return t;
}

void randomise(nn::Parameter& p, Rng& rng, double scale) {
    for (Eigen::Index i = 0; i < p.value.size(); ++i) p.value.data()[i] = float(rng.normal(0.0, scale));
}

// Direct convolution with PyTorch's weight layout, for reference.
Tensor4 naive_conv(const Tensor4& x, const Conv2d& conv) {
    const auto& o = conv.options();
    const int k = conv.kernel(), cin = conv.in_channels(), cout = conv.out_channels();
    const auto oh = cnn::window_output_size(x.shape(1), k, o.stride, o.padding, o.dilation);
    const auto ow = cnn::window_output_size(x.shape(2), k, o.stride, o.padding, o.dilation);
    Tensor4 y({x.shape(0), std::size_t(oh), std::size_t(ow), std::size_t(cout)});
    for (std::size_t n = 0; n < x.shape(0); ++n)
        for (long oy = 0; oy < oh; ++oy)
            for (long ox = 0; ox < ow; ++ox)
                for (int co = 0; co < cout; ++co) {
                    double s = o.bias ? conv.bias.value(0, co) : 0.0;
                    for (int ci = 0; ci < cin; ++ci)
                        for (int ky = 0; ky < k; ++ky)
                            for (int kx = 0; kx < k; ++kx) {
                                const long iy = oy * o.stride - o.padding + ky * o.dilation;
                                const long ix = ox * o.stride - o.padding + kx * o.dilation;
                                if (iy < 0 || ix < 0 || iy >= long(x.shape(1)) || ix >= long(x.shape(2))) continue;
                                s += double(x(n, iy, ix, ci)) * conv.weight.value(co, (ci * k + ky) * k + kx);
                            }
                    y(n, oy, ox, co) = float(s);
                }
    return y;
}

float max_abs_diff(const Tensor4& a, const Tensor4& b) {
    REQUIRE(a.shape() == b.shape());
    float m = 0;
    for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a.data()[i] - b.data()[i]));
    return m;
}

struct ConvCase {
    int cin, cout, k, stride, pad, dil;
    bool bias;
};

}  // namespace

TEST_CASE("Conv2d matches a direct convolution and passes the gradient check") {
    const ConvCase cases[] = {{3, 4, 3, 1, 1, 1, true},  {2, 3, 3, 2, 1, 1, false}, {3, 2, 3, 1, 2, 2, true},
                              {4, 5, 1, 1, 0, 1, true},  {4, 3, 1, 2, 0, 1, false}, {2, 3, 7, 2, 3, 1, false},
                              {3, 3, 2, 2, 0, 1, true}};
    Rng rng(7);
    for (const auto& c : cases) {
        CAPTURE(c.cin);
        CAPTURE(c.k);
        CAPTURE(c.stride);
        CAPTURE(c.pad);
        CAPTURE(c.dil);
        Conv2d conv(c.cin, c.cout, c.k, {.stride = c.stride, .padding = c.pad, .dilation = c.dil, .bias = c.bias});
        randomise(conv.weight, rng, 0.5);
        if (c.bias) randomise(conv.bias, rng, 0.5);
        Tensor4 x = random_map(2, 7, 9, std::size_t(c.cin), rng);
        conv.train(true);
        CHECK(max_abs_diff(conv.forward(x), naive_conv(x, conv)) < 1e-5f);

        Tensor4 dx;
        const auto report = nn::gradcheck(
            conv, [&] { return conv.forward(x); }, [&](const Tensor4& dy) { dx = conv.backward(dy); },
            {nn::grad_input("x", x, dx)});
        CHECK_MESSAGE(report.passed, report.summary());
        CHECK(report.checked > x.size());
    }
}

TEST_CASE("Conv2d: epilogue, large row counts across blocks, and shape errors") {
    Rng rng(3);
    Conv2d conv(8, 16, 3, {.padding = 1, .bias = true});
    randomise(conv.weight, rng, 0.2);
    randomise(conv.bias, rng, 0.2);
    // 2 x 40 x 90 = 7200 output rows: several im2col blocks of 1M / 72 rows.
    const Tensor4 x = random_map(2, 40, 90, 8, rng);
    const Tensor4 r = random_map(2, 40, 90, 16, rng);
    Tensor4 expected = naive_conv(x, conv) + r;
    for (auto& v : expected) v = std::max(v, 0.0f);
    CHECK(max_abs_diff(conv.forward(x, {.residual = &r, .relu = true}), expected) < 1e-4f);

    CHECK_THROWS_AS(conv.forward(random_map(1, 5, 5, 3, rng)), Error);
    CHECK_THROWS_AS(conv.backward(r), Error);  // eval mode keeps nothing for backward
    Conv2d big(2, 2, 5);
    CHECK_THROWS_AS(big.forward(random_map(1, 3, 3, 2, rng)), Error);
}

TEST_CASE("BatchNorm2d in training mode: statistics, running averages, gradients") {
    Rng rng(11);
    cnn::BatchNorm2d bn(3);
    randomise(bn.weight, rng, 1.0);
    randomise(bn.bias, rng, 1.0);
    Tensor4 x = random_map(2, 3, 4, 3, rng, 2.0);
    for (std::size_t i = 0; i < x.size(); i += 3) x.data()[i] += 5.0f;  // channel 0 mean ~5
    bn.train(true);
    const Tensor4& y = bn.forward(x);
    // Per channel, (y - beta) / gamma has zero mean and unit (biased) variance.
    for (int c = 0; c < 3; ++c) {
        double s = 0, s2 = 0, xs = 0, xs2 = 0;
        const int m = 24;
        for (int i = 0; i < m; ++i) {
            const double z = (y.data()[i * 3 + c] - bn.bias.value(0, c)) / bn.weight.value(0, c);
            s += z, s2 += z * z;
            xs += x.data()[i * 3 + c], xs2 += double(x.data()[i * 3 + c]) * x.data()[i * 3 + c];
        }
        CHECK(std::abs(s / m) < 1e-5);
        CHECK(s2 / m == doctest::Approx(1.0).epsilon(1e-3));  // eps = 1e-5 against variance ~4
        const double mean = xs / m, unbiased = (xs2 - m * mean * mean) / (m - 1);
        CHECK(bn.running_mean.value(0, c) == doctest::Approx(0.1 * mean).epsilon(1e-5));
        CHECK(bn.running_var.value(0, c) == doctest::Approx(0.9 + 0.1 * unbiased).epsilon(1e-5));
    }

    for (bool relu : {false, true}) {
        Tensor4 dx;
        const auto report = nn::gradcheck(
            bn, [&] { return bn.forward(x, relu); }, [&](const Tensor4& dy) { dx = bn.backward(dy); },
            {nn::grad_input("x", x, dx)});
        CHECK_MESSAGE(report.passed, report.summary());
    }
}

TEST_CASE("BatchNorm2d's statistics over many row blocks equal a two-pass sum in double") {
    // 2 x 23 x 29 = 1334 pixels: five blocks of 256 and a partial one, merged in block order; a
    // mean of 1000 against a spread of 1, where one pass of squares would lose the variance.
    // 5 channels (not a multiple of a SIMD width) and 16 (one).
    for (const int C : {5, 16}) {
        CAPTURE(C);
        Rng rng(12);
        cnn::BatchNorm2d bn(C);
        Tensor4 x = random_map(2, 23, 29, std::size_t(C), rng, 1.0);
        for (std::size_t i = 0; i < x.size(); ++i) x.data()[i] += 1000.0f + float(i % std::size_t(C));
        bn.train(true);
        bn.forward(x);
        const long m = long(x.size()) / C;
        std::vector<double> mean(std::size_t(C), 0.0), var(std::size_t(C), 0.0);  // biased variance
        for (int c = 0; c < C; ++c) {
            for (long i = 0; i < m; ++i) mean[c] += x.data()[i * C + c];
            mean[c] /= double(m);
            for (long i = 0; i < m; ++i) var[c] += (x.data()[i * C + c] - mean[c]) * (x.data()[i * C + c] - mean[c]);
            var[c] /= double(m);
            CHECK(bn.running_mean.value(0, c) == doctest::Approx(0.1 * mean[c]).epsilon(1e-6));
            CHECK(bn.running_var.value(0, c) == doctest::Approx(0.9 + 0.1 * var[c] * m / (m - 1)).epsilon(1e-6));
        }
        // Backward with the fused ReLU over the same blocks, against its formula in double:
        // dx = gamma / sigma (g - mean(g) - x-hat mean(g x-hat)), g = dy where the output is positive.
        randomise(bn.weight, rng, 1.0);
        const Tensor4 y = bn.forward(x, true);
        const Tensor4 dy = random_map(2, 23, 29, std::size_t(C), rng, 1.0);
        const Tensor4 dx = bn.backward(dy);
        double worst = 0, largest = 0;
        for (int c = 0; c < C; ++c) {
            double sg = 0, sgx = 0;
            const double inv_std = 1.0 / std::sqrt(var[c] + 1e-5);
            const auto g = [&](long i) { return y.data()[i * C + c] > 0 ? double(dy.data()[i * C + c]) : 0.0; };
            const auto xhat = [&](long i) { return (x.data()[i * C + c] - mean[c]) * inv_std; };
            for (long i = 0; i < m; ++i) sg += g(i), sgx += g(i) * xhat(i);
            for (long i = 0; i < m; ++i) {
                const double want =
                    bn.weight.value(0, c) * inv_std * (g(i) - sg / double(m) - xhat(i) * sgx / double(m));
                worst = std::max(worst, std::abs(dx.data()[i * C + c] - want));
                largest = std::max(largest, std::abs(want));
            }
        }
        CHECK_MESSAGE(worst < 1e-3 * largest, "BatchNorm2d backward against its formula: worst error ", worst, " of ",
                      largest);
    }
}

TEST_CASE("Keep::reference: Conv2d and BatchNorm2d backward give Keep::copy's bits; a copy survives its input") {
    // The trunk keeps references to its own maps instead of a copy of each; backward must not
    // tell the difference. The default copy is what lets a caller reuse x before backward.
    Rng rng(13);
    std::vector<nn::Engine> engines{nn::Engine::reference};
    if (onednn::available()) engines.push_back(nn::Engine::onednn);
    for (const auto& setting : {std::pair{5, engines.front()}, std::pair{16, engines.back()}}) {
        const int C = setting.first;  // not a structured binding: Clang's lambdas (CAPTURE) cannot capture one
        const nn::Engine engine = setting.second;
        CAPTURE(C);
        Conv2d conv(C, 8, 3, {.stride = 2, .padding = 1});
        conv.set_engine(engine);
        randomise(conv.weight, rng, 0.3);
        cnn::BatchNorm2d bn(8);
        randomise(bn.weight, rng, 1.0);
        randomise(bn.bias, rng, 0.5);
        conv.train(true);
        bn.train(true);
        const Tensor4 x = random_map(2, 21, 34, std::size_t(C), rng);
        const Tensor4 dy = random_map(2, 11, 17, 8, rng);
        const auto step = [&](Keep keep, bool overwrite) {
            Tensor4 input = x;
            const Tensor4 y = bn.forward(conv.forward(input, {}, keep), true, keep);
            if (overwrite) input.fill(7.0f);  // allowed with a copy only
            conv.weight.grad.setZero();
            const Tensor4 dx = conv.backward(bn.backward(dy));
            return std::tuple{y, dx, Matrix(conv.weight.grad), Matrix(bn.weight.grad)};
        };
        bn.weight.grad.setZero();
        const auto copied = step(Keep::copy, true);
        bn.weight.grad.setZero();
        const auto referenced = step(Keep::reference, false);
        CHECK(std::get<0>(copied) == std::get<0>(referenced));
        CHECK(std::get<1>(copied) == std::get<1>(referenced));
        CHECK(std::get<2>(copied) == std::get<2>(referenced));
        CHECK(std::get<3>(copied) == std::get<3>(referenced));
        CHECK(std::get<1>(copied).size() == x.size());
        // Keep::none keeps nothing: backward refuses rather than read a stale input.
        bn.forward(conv.forward(x, {}, Keep::none), true, Keep::none);
        CHECK_THROWS_WITH_AS(bn.backward(dy), doctest::Contains("kept its input"), r4d::Error);
        CHECK_THROWS_WITH_AS(conv.backward(std::get<0>(copied)), doctest::Contains("keeping its input"), r4d::Error);
    }
}

TEST_CASE("BatchNorm2d in eval (frozen) mode: gradients, and folding into the convolution") {
    Rng rng(5);
    cnn::BatchNorm2d bn(4);
    randomise(bn.weight, rng, 1.0);
    randomise(bn.bias, rng, 1.0);
    randomise(bn.running_mean, rng, 1.0);
    for (Eigen::Index i = 0; i < 4; ++i) bn.running_var.value(0, i) = float(0.5 + rng.uniform());
    Tensor4 x = random_map(1, 5, 6, 4, rng);
    bn.train(false);
    Tensor4 dx;
    const auto report = nn::gradcheck(
        bn, [&] { return bn.forward(x); }, [&](const Tensor4& dy) { dx = bn.backward(dy); },
        {nn::grad_input("x", x, dx)});
    CHECK_MESSAGE(report.passed, report.summary());

    Conv2d conv(3, 4, 3, {.stride = 2, .padding = 1, .bias = true});
    randomise(conv.weight, rng, 0.5);
    randomise(conv.bias, rng, 0.5);
    const Tensor4 in = random_map(2, 9, 8, 3, rng);
    const Tensor4 unfolded = bn.forward(conv.forward(in));
    bn.fold_into(conv);
    CHECK(conv.folded());
    CHECK(max_abs_diff(conv.forward(in), unfolded) < 1e-5f);
    conv.unfold();
    CHECK(max_abs_diff(conv.forward(in), naive_conv(in, conv)) < 1e-5f);
}

TEST_CASE("MaxPool2d 3x3 stride 2 padding 1: values and gradients") {
    Tensor4 x({1, 4, 4, 1});
    for (std::size_t i = 0; i < 16; ++i) x.data()[i] = float(i);
    cnn::MaxPool2d pool(3, 2, 1);
    pool.train(true);
    const Tensor4& y = pool.forward(x);
    REQUIRE(y.shape() == Tensor4::shape_type{1, 2, 2, 1});
    CHECK(y(0, 0, 0, 0) == 5.0f);  // window rows/cols -1..1
    CHECK(y(0, 0, 1, 0) == 7.0f);
    CHECK(y(0, 1, 0, 0) == 13.0f);
    CHECK(y(0, 1, 1, 0) == 15.0f);

    Rng rng(2);
    Tensor4 z = random_map(2, 7, 6, 3, rng);  // distinct values: no ties, no kinks
    Tensor4 dz;
    const auto report = nn::gradcheck([&] { return pool.forward(z); }, [&](const Tensor4& dy) { dz = pool.backward(dy); },
                                      {nn::grad_input("x", z, dz)}, {.step = 1e-3});
    CHECK_MESSAGE(report.passed, report.summary());
}

TEST_CASE("MaxPool2d training: ties go to the first maximum, a NaN takes its cell, and it equals infer") {
    // 1 x 3 x 3 x 19: 2 x 2 cells, windows over rows (and columns) -1..1 and 1..3.
    Tensor4 x({1, 3, 3, 19});
    x.fill(1.0f);
    x(0, 2, 2, 4) = std::numeric_limits<float>::quiet_NaN();
    cnn::MaxPool2d pool(3, 2, 1);
    pool.train(true);
    const Tensor4& y = pool.forward(x);
    REQUIRE(y.shape() == Tensor4::shape_type{1, 2, 2, 19});
    CHECK(std::isnan(y(0, 1, 1, 4)));
    CHECK(y(0, 1, 1, 5) == 1.0f);
    Tensor4 ones(y.shape());
    ones.fill(1.0f);
    const Tensor4& dx = pool.backward(ones);
    // Every value ties: each cell's gradient goes to its window's first pixel (in row, then column
    // order), except the NaN's channel in the last cell, where the NaN took it.
    CHECK(dx(0, 0, 0, 7) == 1.0f);  // cell (0, 0): window starts at pixel (0, 0)
    CHECK(dx(0, 0, 1, 7) == 1.0f);  // cell (0, 1): pixel (0, 1)
    CHECK(dx(0, 1, 1, 7) == 1.0f);  // cell (1, 1): pixel (1, 1)
    CHECK(dx(0, 1, 1, 4) == 0.0f);
    CHECK(dx(0, 2, 2, 4) == 1.0f);
    CHECK(dx(0, 2, 2, 7) == 0.0f);

    Rng rng(6);
    const Tensor4 z = random_map(2, 9, 8, 19, rng);
    Tensor4 inferred;
    pool.infer(z, inferred);
    const Tensor4& trained = pool.forward(z);
    REQUIRE(trained.shape() == inferred.shape());
    CHECK(std::equal(trained.begin(), trained.end(), inferred.begin()));
}

TEST_CASE("MaxPool2d training equals a plain scan of each window, value and argmax, at any channel count") {
    // Values on a grid of eight levels (many ties) and a few NaNs; channel counts below, at and
    // beyond the pool's groups of lanes (8 channels with AVX-512, 4 with AVX), with a remainder.
    for (const std::size_t C : {3u, 8u, 16u, 19u, 64u}) {
        CAPTURE(C);
        Rng rng(C);
        Tensor4 x({2, 9, 11, C});
        for (auto& v : x) v = rng.uniform() < 0.02 ? std::numeric_limits<float>::quiet_NaN() : float(rng.below(8));
        cnn::MaxPool2d pool(3, 2, 1);
        pool.train(true);
        const Tensor4& y = pool.forward(x);
        Tensor4 dy(y.shape());
        for (auto& v : dy) v = float(rng.uniform(-1, 1));
        const Tensor4 dx = pool.backward(dy);
        // The reference: PyTorch's rule written out, first maximum in window order, a NaN wins.
        Tensor4 want_y(y.shape()), want_dx(x.shape());
        want_dx.fill(0.0f);
        const long H = 9, W = 11;
        for (long b = 0; b < 2; ++b)
            for (long oy = 0; oy < long(y.shape(1)); ++oy)
                for (long ox = 0; ox < long(y.shape(2)); ++ox)
                    for (long c = 0; c < long(C); ++c) {
                        float best = -std::numeric_limits<float>::infinity();
                        long at = -1;
                        for (long iy = std::max(0L, 2 * oy - 1); iy < std::min(H, 2 * oy + 2); ++iy)
                            for (long ix = std::max(0L, 2 * ox - 1); ix < std::min(W, 2 * ox + 2); ++ix) {
                                const float v = x(b, iy, ix, c);
                                if (at < 0 || v > best || (std::isnan(v) && !std::isnan(best)))
                                    best = v, at = (iy * W + ix);
                            }
                        want_y(b, oy, ox, c) = best;
                        want_dx(b, at / W, at % W, c) += dy(b, oy, ox, c);
                    }
        CHECK(std::equal(y.begin(), y.end(), want_y.begin(), [](float a, float b) {
            return std::isnan(a) ? std::isnan(b) : a == b;
        }));
        CHECK(std::equal(dx.begin(), dx.end(), want_dx.begin()));  // the same argmax: the same sums
    }
}

TEST_CASE("AdaptiveAvgPool2d: global and 2x3 cells, values and gradients") {
    Rng rng(4);
    Tensor4 x = random_map(2, 5, 7, 3, rng);
    cnn::AdaptiveAvgPool2d global;
    const Tensor4& g = global.forward(x);
    REQUIRE(g.shape() == Tensor4::shape_type{2, 1, 1, 3});
    double s = 0;
    for (std::size_t i = 0; i < 35; ++i) s += x.data()[i * 3 + 1];
    CHECK(g(0, 0, 0, 1) == doctest::Approx(s / 35).epsilon(1e-5));

    cnn::AdaptiveAvgPool2d cells(2, 3);
    // Row cells [0, 3) and [2, 5) overlap, as in PyTorch.
    const Tensor4& c = cells.forward(x);
    CHECK(c(1, 1, 2, 0) == doctest::Approx((x(1, 2, 4, 0) + x(1, 2, 5, 0) + x(1, 2, 6, 0) + x(1, 3, 4, 0) +
                                            x(1, 3, 5, 0) + x(1, 3, 6, 0) + x(1, 4, 4, 0) + x(1, 4, 5, 0) +
                                            x(1, 4, 6, 0)) /
                                           9.0)
                                .epsilon(1e-5));
    for (auto* pool : {&global, &cells}) {
        Tensor4 dx;
        const auto report = nn::gradcheck([&] { return pool->forward(x); },
                                          [&](const Tensor4& dy) { dx = pool->backward(dy); }, {nn::grad_input("x", x, dx)});
        CHECK_MESSAGE(report.passed, report.summary());
    }
}

TEST_CASE("a residual sum with its ReLU, and the ReLU's backward") {
    Tensor4 a({1, 1, 2, 2}), b({1, 1, 2, 2}), t, sum;
    a(0, 0, 0, 0) = -1, a(0, 0, 0, 1) = 2, a(0, 0, 1, 0) = 0, a(0, 0, 1, 1) = 3;
    b.fill(0.5f);
    cnn::add_maps(a, b, sum);
    CHECK(sum(0, 0, 0, 0) == -0.5f);
    cnn::add_maps(a, b, t, true);
    CHECK(t(0, 0, 0, 0) == 0.0f);
    CHECK(t(0, 0, 1, 0) == 0.5f);
    CHECK(t(0, 0, 1, 1) == 3.5f);
    b(0, 0, 1, 0) = 0.0f;  // a sum of exactly 0: the ReLU passes no gradient there
    cnn::add_maps(a, b, t, true);
    Tensor4 g({1, 1, 2, 2}), dg;
    g.fill(1.0f);
    cnn::relu_backward(g, t, dg);
    CHECK(dg(0, 0, 0, 0) == 0.0f);
    CHECK(dg(0, 0, 1, 0) == 0.0f);
    CHECK(dg(0, 0, 0, 1) == 1.0f);
    CHECK_THROWS_WITH_AS(cnn::add_maps(a, Tensor4({1, 1, 2, 3}), t), doctest::Contains("cannot add"), r4d::Error);
    CHECK_THROWS_WITH_AS(cnn::relu_backward(g, Tensor4({1, 2, 2, 1}), dg), doctest::Contains("relu_backward"), r4d::Error);
}
