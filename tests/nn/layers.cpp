// Every layer's backward against finite differences (nn::gradcheck), shapes, errors.
#include <doctest/doctest.h>

#include "r4d/nn.hpp"
#include "test_nn_util.hpp"

using r4d::Matrix;
using r4d::test::sample;
namespace nn = r4d::nn;

TEST_CASE("Linear: gradients, PyTorch layout, default init bounds") {
    r4d::Rng rng(1);
    nn::Linear lin(13, 7, rng);
    CHECK(lin.weight.value.rows() == 7);
    CHECK(lin.weight.value.cols() == 13);
    CHECK(lin.weight.shape == std::vector<std::int64_t>{7, 13});
    CHECK(lin.bias.shape == std::vector<std::int64_t>{7});
    CHECK(nn::parameter_names(lin) == std::vector<std::string>{"weight", "bias"});
    const float bound = 1.0f / std::sqrt(13.0f);
    CHECK(lin.weight.value.cwiseAbs().maxCoeff() <= bound);
    CHECK(lin.bias.value.cwiseAbs().maxCoeff() <= bound);
    CHECK(lin.weight.value.cwiseAbs().maxCoeff() > 0.8f * bound);  // really spread over the range

    const auto r = nn::gradcheck_layer(lin, sample(4, 13, 2));
    CHECK_MESSAGE(r.passed, r.summary());
    CHECK(r.checked == 4 * 13 + 7 * 13 + 7);

    nn::Linear no_bias(5, 3, rng, false);
    CHECK(nn::parameter_names(no_bias) == std::vector<std::string>{"weight"});
    const auto r2 = nn::gradcheck_layer(no_bias, sample(3, 5, 3));
    CHECK_MESSAGE(r2.passed, r2.summary());
}

TEST_CASE("Linear accumulates parameter gradients over backward calls") {
    r4d::Rng rng(1);
    nn::Linear lin(3, 2, rng);
    const Matrix x = sample(4, 3, 5), dy = sample(4, 2, 6);
    lin.forward(x);
    lin.backward(dy);
    const Matrix once = lin.weight.grad;
    lin.forward(x);
    lin.backward(dy);
    CHECK(r4d::test::max_abs_diff(lin.weight.grad, 2.0f * once) < 1e-6f);
    nn::zero_grad(lin);
    CHECK(lin.weight.grad.isZero());
}

TEST_CASE("Linear's kept input: a reference gives a copy's bits, a copy survives its input, none refuses backward") {
    r4d::Rng rng(3);
    const Matrix x0 = sample(6, 5, 7), dy = sample(6, 4, 8);
    const auto step = [&](nn::Keep keep, bool overwrite) {
        r4d::Rng init(4);
        nn::Linear lin(5, 4, init);
        Matrix x = x0;
        lin.forward(x, keep);
        if (overwrite) x.setConstant(9.0f);  // a copy must not see it
        const Matrix dx = lin.backward(dy);
        return std::pair{dx, Matrix(lin.weight.grad)};
    };
    const auto copied = step(nn::Keep::copy, true), referenced = step(nn::Keep::reference, false);
    CHECK(copied.first == referenced.first);
    CHECK(copied.second == referenced.second);
    CHECK(copied.second != step(nn::Keep::reference, true).second);  // a reference reads the caller's rows

    nn::Linear lin(5, 4, rng);
    lin.forward(x0);
    lin.forward(x0, nn::Keep::none);  // inference after a training forward: nothing stale is used
    CHECK_THROWS_WITH_AS(lin.backward(dy), doctest::Contains("kept its input"), r4d::Error);
}

TEST_CASE("LayerNorm, with and without affine") {
    nn::LayerNorm ln(6);
    ln.weight.value = sample(1, 6, 7, 0.5, 1.5);
    ln.bias.value = sample(1, 6, 8);
    CHECK(nn::parameter_names(ln) == std::vector<std::string>{"weight", "bias"});
    auto r = nn::gradcheck_layer(ln, sample(5, 6, 9, -2.0, 2.0));
    CHECK_MESSAGE(r.passed, r.summary());

    nn::LayerNorm plain(6, 1e-5f, false);
    CHECK(nn::parameter_count(plain) == 0);
    const Matrix y = plain.forward(sample(3, 6, 10, 100.0, 101.0));  // large mean: two-pass variance
    for (Eigen::Index i = 0; i < 3; ++i) {
        CHECK(std::abs(y.row(i).mean()) < 1e-4f);
        CHECK(std::abs(y.row(i).squaredNorm() / 6.0f - 1.0f) < 1e-3f);
    }
    r = nn::gradcheck_layer(plain, sample(5, 6, 11, -2.0, 2.0));
    CHECK_MESSAGE(r.passed, r.summary());
}

TEST_CASE("activations: ReLU, SELU, Softplus") {
    const Matrix x = sample(6, 5, 12, -3.0, 3.0);
    nn::ReLU relu;
    auto r = nn::gradcheck_layer(relu, x);
    CHECK_MESSAGE(r.passed, r.summary());
    nn::SELU selu;
    r = nn::gradcheck_layer(selu, x);
    CHECK_MESSAGE(r.passed, r.summary());
    for (float beta : {1.0f, 2.0f}) {
        nn::Softplus sp(beta, 4.0f);  // a low threshold so both branches are exercised
        r = nn::gradcheck_layer(sp, x);
        CHECK_MESSAGE(r.passed, r.summary());
    }
    nn::Softplus sp;
    const Matrix big = Matrix::Constant(1, 2, 80.0f);  // exp(80) overflows float: the threshold guards it
    CHECK(r4d::all_finite(sp.forward(big)));
    CHECK(sp.forward(big)(0, 0) == 80.0f);
}

TEST_CASE("SetSoftmax: stable, sums to one per set and head, correct gradients") {
    const nn::Sets sets = nn::Sets::from_sizes({3, 1, 0, 4});
    Matrix scores = sample(8, 2, 13, -2.0, 2.0);
    nn::SetSoftmax sm;
    Matrix huge = scores;
    huge.array() += 1000.0f;  // exp(1000) overflows: the shift by the set's maximum must hold
    const Matrix y = sm.forward(huge, sets);
    CHECK(r4d::all_finite(y));
    for (Eigen::Index s = 0; s < sets.count(); ++s)
        if (sets.size(s) > 0)
            for (Eigen::Index k = 0; k < 2; ++k)
                CHECK(y.middleRows(sets.begin(s), sets.size(s)).col(k).sum() == doctest::Approx(1.0f).epsilon(1e-5));
    CHECK(y(3, 0) == 1.0f);  // a set of one

    Matrix dx;
    auto r = nn::gradcheck([&] { return Matrix(sm.forward(scores, sets)); },
                           [&](const Matrix& dy) { dx = sm.backward(dy); }, {nn::grad_input("scores", scores, dx)});
    CHECK_MESSAGE(r.passed, r.summary());
}

TEST_CASE("MeanPool and WeightedSumPool over sets") {
    const nn::Sets sets = nn::Sets::from_sizes({2, 0, 3});
    Matrix x = sample(5, 4, 14);
    nn::MeanPool mean;
    const Matrix y = mean.forward(x, sets);
    CHECK(y.rows() == 3);
    CHECK(y.row(1).isZero());
    CHECK(r4d::test::max_abs_diff(y.row(2), (x.row(2) + x.row(3) + x.row(4)) / 3.0f) < 1e-6f);
    Matrix dx;
    auto r = nn::gradcheck([&] { return Matrix(mean.forward(x, sets)); },
                           [&](const Matrix& dy) { dx = mean.backward(dy); }, {nn::grad_input("x", x, dx)});
    CHECK_MESSAGE(r.passed, r.summary());

    for (Eigen::Index heads : {1, 2}) {
        CAPTURE(heads);
        Matrix w = sample(5, heads, 15, 0.0, 1.0);
        nn::WeightedSumPool pool;
        Matrix dxw, dw;
        r = nn::gradcheck([&] { return Matrix(pool.forward(x, w, sets)); },
                          [&](const Matrix& dy) {
                              const auto g = pool.backward(dy);
                              dxw = g.x;
                              dw = g.weights;
                          },
                          {nn::grad_input("x", x, dxw), nn::grad_input("weights", w, dw)});
        CHECK_MESSAGE(r.passed, r.summary());
    }
}

TEST_CASE("MLP: names, structure, gradients") {
    r4d::Rng rng(3);
    nn::MLP<> mlp({5, 8, 6, 3}, rng, {.last_activation = false});
    CHECK(nn::parameter_names(mlp) ==
          std::vector<std::string>{"layers.0.linear.weight", "layers.0.linear.bias", "layers.0.norm.weight",
                                   "layers.0.norm.bias", "layers.1.linear.weight", "layers.1.linear.bias",
                                   "layers.1.norm.weight", "layers.1.norm.bias", "layers.2.linear.weight",
                                   "layers.2.linear.bias"});
    std::vector<std::string> prefixed;
    mlp.visit_parameters([&](const std::string& n, nn::Parameter&) { prefixed.push_back(n); }, "geo.mlp");
    CHECK(prefixed.front() == "geo.mlp.layers.0.linear.weight");
    CHECK(mlp.in_features() == 5);
    CHECK(mlp.out_features() == 3);
    auto r = nn::gradcheck_layer(mlp, sample(4, 5, 19));
    CHECK_MESSAGE(r.passed, r.summary());

    nn::MLP<nn::SELU> disnet({4, 6, 1}, rng, {.norm = false, .last_activation = true});
    CHECK(nn::parameter_names(disnet).size() == 4);
    r = nn::gradcheck_layer(disnet, sample(3, 4, 23));  // seed 20 puts a unit within 2e-3 of the kink
    CHECK_MESSAGE(r.passed, r.summary());
}

TEST_CASE("losses: gradients for every reduction, masks") {
    Matrix pred = sample(4, 3, 21, -2.0, 2.0);
    const Matrix target = sample(4, 3, 22, -2.0, 2.0);
    Matrix mask = Matrix::Ones(4, 3);
    mask(1, 2) = 0.0f;
    Matrix row_mask = Matrix::Ones(4, 1);
    row_mask(3, 0) = 0.0f;
    auto check = [&](auto& loss, const Matrix* m) {
        Matrix dpred;
        auto r = nn::gradcheck([&] { return loss.forward(pred, target, m); },
                               [&](float dl) { dpred = dl * loss.grad(); }, {nn::grad_input("prediction", pred, dpred)});
        CHECK_MESSAGE(r.passed, r.summary());
    };
    for (auto red : {nn::Reduction::Mean, nn::Reduction::Sum, nn::Reduction::None}) {
        CAPTURE(static_cast<int>(red));
        for (const Matrix* m : std::vector<const Matrix*>{nullptr, &mask, &row_mask}) {
            nn::SmoothL1Loss s(0.5f, red);
            check(s, m);
            nn::L1Loss l1(red);
            check(l1, m);
            nn::MSELoss mse(red);
            check(mse, m);
        }
    }
    nn::MSELoss mse;
    const float masked = mse.forward(pred, target, &row_mask);
    CHECK(masked == doctest::Approx((pred - target).topRows(3).squaredNorm() / 9.0f).epsilon(1e-5));
    CHECK(mse.elements().row(3).isZero());
    const Matrix none = Matrix::Zero(4, 1);
    CHECK(mse.forward(pred, target, &none) == 0.0f);  // nothing selected: 0, no NaN
    CHECK(mse.grad().isZero());
    nn::SmoothL1Loss l1_like(0.0f, nn::Reduction::Sum);  // beta = 0 is L1
    CHECK(l1_like.forward(pred, target) == doctest::Approx((pred - target).cwiseAbs().sum()).epsilon(1e-5));
}

TEST_CASE("bad input raises r4d::Error naming the shapes") {
    r4d::Rng rng(4);
    nn::Linear lin(12, 3, rng);
    try {
        lin.forward(Matrix::Zero(4, 13));
        FAIL("no error");
    } catch (const r4d::Error& e) {
        CHECK(std::string(e.what()).find("[4 x 13] vs expected in=12") != std::string::npos);
    }
    Matrix bad = Matrix::Zero(2, 12);
    bad(1, 3) = std::numeric_limits<float>::quiet_NaN();
    CHECK_THROWS_AS(lin.forward(bad), r4d::Error);
    bad(1, 3) = std::numeric_limits<float>::infinity();
    CHECK_THROWS_AS(lin.forward(bad), r4d::Error);
    lin.forward(Matrix::Zero(2, 12));
    CHECK_THROWS_AS(lin.backward(Matrix::Zero(2, 4)), r4d::Error);
    CHECK_THROWS_AS(nn::Linear(0, 3), r4d::Error);

    nn::LayerNorm ln(4);
    CHECK_THROWS_WITH_AS(ln.forward(Matrix::Zero(2, 5)), doctest::Contains("[2 x 5] vs expected in=4"), r4d::Error);
    nn::ReLU relu;
    CHECK_THROWS_AS(relu.forward(bad), r4d::Error);
    nn::SetSoftmax sm;
    CHECK_THROWS_WITH_AS(sm.forward(Matrix::Zero(3, 1), nn::Sets::from_sizes({2, 2})), doctest::Contains("[3 x 1]"),
                         r4d::Error);
    CHECK_THROWS_AS(nn::Sets({0, 3, 2}), r4d::Error);
    nn::WeightedSumPool pool;
    CHECK_THROWS_AS(pool.forward(Matrix::Zero(3, 5), Matrix::Zero(3, 2), nn::Sets::from_sizes({3})), r4d::Error);
    const Matrix b = Matrix::Zero(3, 2);
    nn::SmoothL1Loss loss;
    CHECK_THROWS_WITH_AS(loss.forward(Matrix::Zero(2, 3), Matrix::Zero(3, 2)),
                         doctest::Contains("prediction [2 x 3] vs target [3 x 2]"), r4d::Error);
    CHECK_THROWS_AS(loss.forward(Matrix::Zero(2, 3), Matrix::Zero(2, 3), &b), r4d::Error);
    nn::MLP<> mlp({3, 4}, rng);
    CHECK_THROWS_AS(mlp.forward(Matrix::Zero(1, 4)), r4d::Error);
}

TEST_CASE("initialisers follow PyTorch's bounds and spreads") {
    r4d::Rng rng(5);
    nn::Parameter w(200, 300);
    nn::init::kaiming_uniform(w, rng);
    CHECK(w.value.cwiseAbs().maxCoeff() <= std::sqrt(6.0f / 300.0f));
    auto var = [](const nn::Parameter& p) { return p.value.squaredNorm() / static_cast<float>(p.size()); };
    CHECK(var(w) == doctest::Approx(2.0f / 300.0f).epsilon(0.03));
    nn::init::kaiming_normal(w, rng, 0.0, nn::init::FanMode::Out);
    CHECK(var(w) == doctest::Approx(2.0f / 200.0f).epsilon(0.03));
    nn::init::xavier_uniform(w, rng);
    CHECK(w.value.cwiseAbs().maxCoeff() <= std::sqrt(6.0f / 500.0f));
    CHECK(var(w) == doctest::Approx(2.0f / 500.0f).epsilon(0.03));
    nn::init::xavier_normal(w, rng, 2.0);
    CHECK(var(w) == doctest::Approx(4.0f * 2.0f / 500.0f).epsilon(0.03));
    nn::Parameter conv({8, 4, 3, 3}, 8, 36);
    CHECK(nn::init::fans(conv).in == 36.0);
    CHECK(nn::init::fans(conv).out == 72.0);
    r4d::Rng a(9), b(9);
    nn::Linear la(7, 5, a), lb(7, 5, b);
    CHECK((la.weight.value.array() == lb.weight.value.array()).all());  // same seed, same weights
}
