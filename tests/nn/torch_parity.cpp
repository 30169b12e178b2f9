// Forward values, backward values, optimiser steps and schedules against PyTorch 1.13
// (fixtures written by tools/torch/make_nn_fixtures.py).
#include <doctest/doctest.h>

#include "r4d/nn.hpp"
#include "test_nn_util.hpp"

using r4d::Matrix;
using r4d::test::load_nn_fixture;
using r4d::test::max_abs_diff;
using r4d::test::to_matrix;
namespace nn = r4d::nn;

TEST_CASE("Linear and LayerNorm match torch forward and backward") {
    const auto j = load_nn_fixture("layers.json");
    {
        const auto& f = j["linear"];
        nn::Linear lin(13, 7);
        lin.weight.value = to_matrix(f["weight"]);
        lin.bias.value = to_matrix(f["bias"]);
        CHECK(max_abs_diff(lin.forward(to_matrix(f["x"])), to_matrix(f["y"])) < 1e-5f);
        CHECK(max_abs_diff(lin.backward(to_matrix(f["dy"])), to_matrix(f["dx"])) < 1e-5f);
        CHECK(max_abs_diff(lin.weight.grad, to_matrix(f["dweight"])) < 1e-5f);
        CHECK(max_abs_diff(lin.bias.grad, to_matrix(f["dbias"])) < 1e-5f);
    }
    {
        const auto& f = j["layer_norm"];
        nn::LayerNorm ln(6, f["eps"].get<float>());
        ln.weight.value = to_matrix(f["weight"]);
        ln.bias.value = to_matrix(f["bias"]);
        CHECK(max_abs_diff(ln.forward(to_matrix(f["x"])), to_matrix(f["y"])) < 1e-5f);
        CHECK(max_abs_diff(ln.backward(to_matrix(f["dy"])), to_matrix(f["dx"])) < 1e-5f);
        CHECK(max_abs_diff(ln.weight.grad, to_matrix(f["dweight"])) < 1e-5f);
        CHECK(max_abs_diff(ln.bias.grad, to_matrix(f["dbias"])) < 1e-5f);
    }
}

TEST_CASE("SELU, Softplus and SetSoftmax match torch") {
    const auto j = load_nn_fixture("layers.json");
    nn::SELU selu;
    CHECK(max_abs_diff(selu.forward(to_matrix(j["selu"]["x"])), to_matrix(j["selu"]["y"])) < 1e-5f);
    for (const auto& f : j["softplus"]) {
        nn::Softplus sp(f["beta"].get<float>(), f["threshold"].get<float>());
        CHECK(max_abs_diff(sp.forward(to_matrix(f["x"])), to_matrix(f["y"])) < 1e-5f);
    }
    const auto& f = j["set_softmax"];
    nn::SetSoftmax sm;
    const auto sets = nn::Sets::from_sizes(f["sizes"].get<std::vector<Eigen::Index>>());
    CHECK(max_abs_diff(sm.forward(to_matrix(f["scores"]), sets), to_matrix(f["y"])) < 1e-6f);
}

TEST_CASE("MLP with r4d's parameter names matches the torch module") {
    const auto f = load_nn_fixture("layers.json")["mlp"];
    r4d::Rng rng(0);
    nn::MLP<> mlp(f["widths"].get<std::vector<Eigen::Index>>(), rng, {.last_activation = false});
    std::size_t bound = 0;
    mlp.visit_parameters([&](const std::string& name, nn::Parameter& p) {
        REQUIRE_MESSAGE(f["state"].contains(name), name);
        p.value = to_matrix(f["state"][name]);
        ++bound;
    });
    CHECK(bound == f["state"].size());  // the same names on both sides, none left over
    CHECK(max_abs_diff(mlp.forward(to_matrix(f["x"])), to_matrix(f["y"])) < 1e-5f);
}

TEST_CASE("losses match torch values, elementwise values and gradients") {
    const auto j = load_nn_fixture("losses.json");
    const Matrix pred = to_matrix(j["pred"]), target = to_matrix(j["target"]), mask = to_matrix(j["mask"]);
    const float beta = j["beta"].get<float>();
    int cases = 0;
    for (const auto& c : j["cases"]) {
        const std::string name = c["loss"], red_name = c["reduction"];
        CAPTURE(name);
        CAPTURE(red_name);
        const nn::Reduction red = red_name == "mean" ? nn::Reduction::Mean
                                  : red_name == "sum" ? nn::Reduction::Sum
                                                      : nn::Reduction::None;
        const Matrix* m = c["masked"].get<bool>() ? &mask : nullptr;
        auto verify = [&](auto&& loss) {
            CHECK(loss.forward(pred, target, m) == doctest::Approx(c["value"].get<float>()).epsilon(1e-5));
            CHECK(max_abs_diff(loss.elements(), to_matrix(c["elements"])) < 1e-5f);
            CHECK(max_abs_diff(loss.grad(), to_matrix(c["grad"])) < 1e-6f);
            ++cases;
        };
        if (name == "smooth_l1") verify(nn::SmoothL1Loss(beta, red));
        if (name == "l1") verify(nn::L1Loss(red));
        if (name == "mse") verify(nn::MSELoss(red));
    }
    CHECK(cases == 18);
}

namespace {
// The optimiser fixture's problem: Linear(4 -> 3), MSE (mean) on fixed data.
struct Problem {
    Matrix x, y;
    nn::Linear lin{4, 3};
    nn::MSELoss loss;
    explicit Problem(const nlohmann::json& j) : x(to_matrix(j["x"])), y(to_matrix(j["y"])) {
        lin.weight.value = to_matrix(j["weight"]);
        lin.bias.value = to_matrix(j["bias"]);
    }
    void gradient() {
        nn::zero_grad(lin);
        loss.forward(lin.forward(x), y);
        lin.backward(loss.grad());
    }
};
}  // namespace

TEST_CASE("SGD, Adam and AdamW steps match torch.optim for 5 iterations") {
    const auto j = load_nn_fixture("optim.json");
    for (const auto& run : j["runs"]) {
        const std::string name = run["optimizer"];
        const auto& o = run["options"];
        CAPTURE(name);
        CAPTURE(o.dump());
        Problem p(j);
        auto follow = [&](auto&& opt) {
            for (const auto& expected : run["trace"]) {
                p.gradient();
                opt.step(p.lin);
                CHECK(max_abs_diff(p.lin.weight.value, to_matrix(expected["weight"])) < 2e-6f);
                CHECK(max_abs_diff(p.lin.bias.value, to_matrix(expected["bias"])) < 2e-6f);
            }
        };
        if (name == "sgd")
            follow(nn::SGD({.lr = o["lr"],
                            .momentum = o.value("momentum", 0.0),
                            .weight_decay = o.value("weight_decay", 0.0),
                            .nesterov = o.value("nesterov", false)}));
        else {
            const nn::AdamOptions a{.lr = o["lr"],
                                    .beta1 = o.value("beta1", 0.9),
                                    .beta2 = o.value("beta2", 0.999),
                                    .eps = o.value("eps", 1e-8),
                                    .weight_decay = o.value("weight_decay", name == "adamw" ? 1e-2 : 0.0)};
            if (name == "adam")
                follow(nn::Adam(a));
            else
                follow(nn::AdamW(a));
        }
    }
}

TEST_CASE("clip_grad_norm matches torch.nn.utils.clip_grad_norm_") {
    const auto j = load_nn_fixture("optim.json");
    Problem p(j);
    p.gradient();
    const double norm = nn::clip_grad_norm(p.lin, j["clip"]["max_norm"].get<double>());
    CHECK(norm == doctest::Approx(j["clip"]["norm"].get<double>()).epsilon(1e-5));
    CHECK(max_abs_diff(p.lin.weight.grad, to_matrix(j["clip"]["dweight"])) < 1e-7f);
    CHECK(max_abs_diff(p.lin.bias.grad, to_matrix(j["clip"]["dbias"])) < 1e-7f);
    p.lin.weight.grad(0, 0) = std::numeric_limits<float>::quiet_NaN();
    CHECK_THROWS_AS(nn::clip_grad_norm(p.lin, 1.0), r4d::Error);
}

TEST_CASE("optimiser state is bound to the parameters of the first step") {
    Problem p(load_nn_fixture("optim.json"));
    nn::Adam adam;
    p.gradient();
    adam.step(p.lin);
    nn::Linear other(4, 2);
    CHECK_THROWS_WITH_AS(adam.step(other), doctest::Contains("changed since the first step"), r4d::Error);
    p.lin.bias.frozen = true;  // one trainable parameter fewer
    CHECK_THROWS_AS(adam.step(p.lin), r4d::Error);
    const Matrix before = p.lin.bias.value;
    nn::SGD sgd({.lr = 0.1});
    sgd.step(p.lin);
    CHECK((p.lin.bias.value.array() == before.array()).all());  // frozen: untouched
}

TEST_CASE("schedules match torch.optim.lr_scheduler") {
    const auto j = load_nn_fixture("schedules.json");
    auto compare = [](const nn::Schedule& s, const nlohmann::json& lrs) {
        for (std::size_t t = 0; t < lrs.size(); ++t) {
            CAPTURE(t);
            CHECK(s(static_cast<std::int64_t>(t)) == doctest::Approx(lrs[t].get<double>()).epsilon(1e-9));
        }
    };
    const auto& w = j["linear_warmup"];
    compare(nn::linear_warmup(w["iters"], w["start_factor"]), w["lr"]);
    const auto& s = j["step_decay"];
    compare(nn::step_decay(s["milestones"].get<std::vector<std::int64_t>>(), s["gamma"]), s["lr"]);
    const auto& c = j["cosine"];
    compare(nn::cosine_decay(c["total"], c["min_factor"]), c["lr"]);
    const auto& wc = j["warmup_then_cosine"];
    compare(nn::sequence(nn::linear_warmup(wc["warmup"], wc["start_factor"]), wc["warmup"], nn::cosine_decay(wc["total"])),
            wc["lr"]);
    const auto& ws = j["warmup_times_step"];
    compare(nn::linear_warmup(ws["warmup"], ws["start_factor"]) *
                nn::step_decay(ws["milestones"].get<std::vector<std::int64_t>>(), ws["gamma"]),
            ws["lr"]);
}

TEST_CASE("the paper's schedule: warm-up, then x0.1 at epochs 16 and 22 of 24") {
    const std::int64_t ipe = 100;
    const auto s = nn::linear_warmup(500, 0.001) * nn::step_decay_epochs({16, 22}, ipe);
    CHECK(s(0) == doctest::Approx(0.001));
    CHECK(s(500) == 1.0);
    CHECK(s(16 * ipe - 1) == 1.0);
    CHECK(s(16 * ipe) == doctest::Approx(0.1));
    CHECK(s(22 * ipe) == doctest::Approx(0.01));
    CHECK(s(24 * ipe - 1) == doctest::Approx(0.01));
    CHECK(nn::cosine_decay(10, 0.1)(25) == doctest::Approx(0.1));  // held at the floor after the end
    CHECK_THROWS_AS(nn::step_decay({22, 16}), r4d::Error);
    CHECK_THROWS_AS(s(-1), r4d::Error);
}
