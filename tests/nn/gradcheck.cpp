// The gradient checker itself: it passes a correct backward, fails broken ones (wrong factor,
// missing parameter gradient, wrong index), excuses kinks only within limits, and works on
// xtensor inputs, several inputs and scalar outputs.
#include <doctest/doctest.h>

#include <cmath>

#include "r4d/nn/gradcheck.hpp"

namespace {

using r4d::Matrix;
using r4d::nn::Parameter;

// y = a * x^2 + b (elementwise; a, b: [1 x cols]). `bug` selects a deliberately broken backward.
struct Square {
    Parameter a{1, 3}, b{1, 3};
    Matrix x;
    int bug = 0;

    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        f(r4d::nn::join(prefix, "a"), a);
        f(r4d::nn::join(prefix, "b"), b);
    }
    Matrix forward(const Matrix& in) {
        x = in;
        Matrix y = x.array().square().matrix();
        for (Eigen::Index r = 0; r < y.rows(); ++r)
            y.row(r) = (y.row(r).array() * a.value.row(0).array() + b.value.row(0).array()).matrix();
        return y;
    }
    Matrix backward(const Matrix& dy) {
        for (Eigen::Index r = 0; r < dy.rows(); ++r) {
            a.grad.row(0).array() += dy.row(r).array() * x.row(r).array().square();
            if (bug != 2) b.grad.row(0) += dy.row(r);  // bug 2: forgets the bias gradient
        }
        Matrix dx(x.rows(), x.cols());
        for (Eigen::Index r = 0; r < dy.rows(); ++r)
            dx.row(r) = (dy.row(r).array() * a.value.row(0).array() * x.row(r).array()).matrix() *
                        (bug == 1 ? 1.0f : 2.0f);  // bug 1: drops the factor 2
        if (bug == 3) dx.row(0).swap(dx.row(1));      // bug 3: gradient of the wrong item
        return dx;
    }
};

Matrix sample(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed) {
    r4d::Rng rng(seed);
    Matrix m(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.uniform(-1.0, 1.0));
    return m;
}

Square make_square(int bug) {
    Square s;
    s.a.value = sample(1, 3, 1);
    s.b.value = sample(1, 3, 2);
    s.bug = bug;
    return s;
}

}  // namespace

TEST_CASE("gradcheck passes a correct backward and reports what it compared") {
    Square s = make_square(0);
    const auto r = r4d::nn::gradcheck_layer(s, sample(4, 3, 3));
    CHECK_MESSAGE(r.passed, r.summary());
    CHECK(r.checked == 12 + 3 + 3);
    CHECK(r.failed == 0);
    CHECK(r.worst.error <= r.worst.allowed);
}

TEST_CASE("gradcheck fails deliberately broken backwards and names the worst entry") {
    for (int bug : {1, 2, 3}) {
        CAPTURE(bug);
        Square s = make_square(bug);
        const auto r = r4d::nn::gradcheck_layer(s, sample(4, 3, 3));
        CHECK_FALSE(r.passed);
        CHECK(r.failed > 0);
        CHECK(r.worst.error > r.worst.allowed);
        if (bug == 2) CHECK(r.worst.name == "b");
        if (bug != 2) CHECK(r.worst.name == "x");
        CHECK(r.summary().find("FAILED") != std::string::npos);
    }
}

TEST_CASE("gradcheck skips frozen parameters") {
    Square s = make_square(2);  // broken bias gradient, but the bias is frozen
    s.b.frozen = true;
    const auto r = r4d::nn::gradcheck_layer(s, sample(4, 3, 3));
    CHECK_MESSAGE(r.passed, r.summary());
    CHECK(r.checked == 12 + 3);
}

TEST_CASE("gradcheck handles several xtensor inputs and a scalar output") {
    // f(u, v) = sum(u * v^3) over two {2, 2, 3} tensors.
    xt::xtensor<float, 3> u = xt::zeros<float>({2, 2, 3}), v = u, du = u, dv = u;
    r4d::Rng rng(7);
    for (std::size_t i = 0; i < u.size(); ++i) {
        u.data()[i] = static_cast<float>(rng.uniform(-1, 1));
        v.data()[i] = static_cast<float>(rng.uniform(-1, 1));
    }
    auto forward = [&] {
        double s = 0;
        for (std::size_t i = 0; i < u.size(); ++i) s += u.data()[i] * std::pow(v.data()[i], 3.0f);
        return static_cast<float>(s);
    };
    float v_factor = 3.0f;
    auto backward = [&](float dl) {
        for (std::size_t i = 0; i < u.size(); ++i) {
            du.data()[i] = dl * std::pow(v.data()[i], 3.0f);
            dv.data()[i] = dl * v_factor * u.data()[i] * v.data()[i] * v.data()[i];
        }
    };
    const std::vector<r4d::nn::GradInput> inputs{r4d::nn::grad_input("u", u, du), r4d::nn::grad_input("v", v, dv)};
    auto r = r4d::nn::gradcheck(forward, backward, inputs);
    CHECK_MESSAGE(r.passed, r.summary());
    CHECK(r.checked == 24);

    v_factor = 2.0f;
    r = r4d::nn::gradcheck(forward, backward, inputs);
    CHECK_FALSE(r.passed);
    CHECK(r.worst.name == "v");
}

TEST_CASE("gradcheck excuses a kink only with a valid one-sided derivative, within limits") {
    // relu(x) with x just below 0: the central difference straddles the kink.
    Matrix x(1, 4);
    x << -0.004f, 0.5f, -0.5f, 0.8f;
    Matrix dx;
    bool broken = false;
    auto forward = [&] { return Matrix((x.array() > 0.0f).select(x, 0.0f)); };
    auto backward = [&](const Matrix& dy) {
        dx = (x.array() > 0.0f).select(dy, 0.0f);
        if (broken) dx(0, 0) = -5.0f * dy(0, 0);  // not between the one-sided slopes
    };
    r4d::nn::GradCheckOptions opt;
    opt.max_kink_fraction = 0.25;
    auto r = r4d::nn::gradcheck(forward, backward, {r4d::nn::grad_input("x", x, dx)}, opt);
    CHECK_MESSAGE(r.passed, r.summary());
    CHECK(r.excused == 1);

    opt.max_kink_fraction = 0.1;  // one kink of four entries is too many now
    r = r4d::nn::gradcheck(forward, backward, {r4d::nn::grad_input("x", x, dx)}, opt);
    CHECK_FALSE(r.passed);

    broken = true;
    opt.max_kink_fraction = 0.25;
    r = r4d::nn::gradcheck(forward, backward, {r4d::nn::grad_input("x", x, dx)}, opt);
    CHECK_FALSE(r.passed);
    CHECK(r.failed == 1);
}

TEST_CASE("gradcheck subsamples large tensors deterministically and restores every value") {
    Square s = make_square(0);
    const Matrix x = sample(50, 3, 4);
    const Matrix a0 = s.a.value;
    r4d::nn::GradCheckOptions opt;
    opt.max_entries_per_tensor = 20;
    const auto r1 = r4d::nn::gradcheck_layer(s, x, opt);
    const auto r2 = r4d::nn::gradcheck_layer(s, x, opt);
    CHECK_MESSAGE(r1.passed, r1.summary());
    CHECK(r1.checked < 150 + 6);
    CHECK(r1.checked == r2.checked);
    CHECK(r1.worst.numeric == r2.worst.numeric);
    CHECK((s.a.value.array() == a0.array()).all());
}
