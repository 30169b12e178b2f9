#pragma once
// Checks shared by the estimator tests.
#include <doctest/doctest.h>

#include <r4d/estimator.hpp>
#include <r4d/nn/gradcheck.hpp>

#include <span>
#include <vector>

namespace r4d::test {

inline std::vector<const Frame*> pointers(const std::vector<Frame>& frames) {
    std::vector<const Frame*> p;
    for (const Frame& f : frames) p.push_back(&f);
    return p;
}

// Whole-estimator gradient check: the loss of train_step (with loss weights w) as a function of
// every parameter that is not frozen.
template <class Est>
void check_estimator_gradients(Est& est, const std::vector<Frame>& frames, std::span<const double> offsets = {},
                               const LossWeights& w = {}) {
    const auto batch = pointers(frames);
    auto loss = [&] { return est.train_step(batch, offsets, w).total; };
    auto backward = [&](double dy) {
        nn::zero_grad(est);
        est.train_step(batch, offsets, w);
        est.visit_parameters([&](const std::string&, nn::Parameter& p) { p.grad *= static_cast<float>(dy); });
    };
    nn::GradCheckOptions opt;
    opt.max_entries_per_tensor = 24;
    opt.step = 1e-3;
    const auto report = nn::gradcheck(est, loss, backward, {}, opt);
    CHECK_MESSAGE(report.passed, report.summary());
    CHECK(report.checked > 0);
}

}  // namespace r4d::test
