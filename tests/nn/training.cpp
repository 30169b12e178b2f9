// End to end: an MLP learns a smooth 2-D regression with Adam and a schedule, deterministically.
#include <doctest/doctest.h>

#include <cmath>

#include "r4d/nn.hpp"

using r4d::Matrix;
namespace nn = r4d::nn;

namespace {

struct Result {
    float initial_mse = 0.0f, final_mse = 0.0f, test_mse = 0.0f;
    std::vector<Matrix> weights;
};

// y = sin(2 x0) + 0.5 x1^2 on [-1, 1]^2; 256 training and 256 test points.
void make_data(r4d::Rng& rng, Matrix& x, Matrix& y) {
    x.resize(256, 2);
    y.resize(256, 1);
    for (Eigen::Index i = 0; i < 256; ++i) {
        x(i, 0) = static_cast<float>(rng.uniform(-1.0, 1.0));
        x(i, 1) = static_cast<float>(rng.uniform(-1.0, 1.0));
        y(i, 0) = std::sin(2.0f * x(i, 0)) + 0.5f * x(i, 1) * x(i, 1);
    }
}

Result train(std::uint64_t seed, int steps) {
    r4d::Rng rng(seed);
    Matrix x, y, xt, yt;
    make_data(rng, x, y);
    make_data(rng, xt, yt);
    nn::MLP<> mlp({2, 32, 32, 1}, rng, {.last_activation = false});
    nn::Adam adam({.lr = 1e-2});
    const nn::Schedule schedule = nn::linear_warmup(20, 0.1) * nn::cosine_decay(steps, 0.01);
    nn::MSELoss loss;
    Result r;
    for (int t = 0; t < steps; ++t) {
        nn::zero_grad(mlp);
        const float value = loss.forward(mlp.forward(x), y);
        if (t == 0) r.initial_mse = value;
        mlp.backward(loss.grad());
        nn::clip_grad_norm(mlp, 5.0);
        adam.set_lr(1e-2 * schedule(t));
        adam.step(mlp);
    }
    r.final_mse = loss.forward(mlp.forward(x), y);
    r.test_mse = loss.forward(mlp.forward(xt), yt);
    mlp.visit_parameters([&](const std::string&, nn::Parameter& p) { r.weights.push_back(p.value); });
    return r;
}

}  // namespace

TEST_CASE("an MLP [2, 32, 32, 1] fits sin(2 x0) + 0.5 x1^2 to MSE < 2e-3 in 400 Adam steps, bit for bit") {
    const Result a = train(42, 400);
    MESSAGE("initial MSE " << a.initial_mse << ", final train MSE " << a.final_mse << ", test MSE " << a.test_mse);
    CHECK(a.initial_mse > 0.1f);
    CHECK(a.final_mse < 2e-3f);
    CHECK(a.test_mse < 4e-3f);

    const Result b = train(42, 400);
    REQUIRE(a.weights.size() == b.weights.size());
    for (std::size_t i = 0; i < a.weights.size(); ++i)
        CHECK((a.weights[i].array() == b.weights[i].array()).all());  // same seed: identical weights

    const Result c = train(43, 400);
    CHECK((a.weights[0].array() != c.weights[0].array()).any());  // another seed: other weights
}
