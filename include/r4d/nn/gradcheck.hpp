#pragma once
// The one generic gradient checker of r4d (in the spirit of dlib's test_layer): it compares every
// analytic gradient of a component (its inputs and all non-frozen parameters) with central finite
// differences and reports the worst entry.
//
// How it works
//   1. zero the component's parameter gradients, run forward() once, draw a fixed random weight
//      vector w (uniform in [-1, 1], from r4d::Rng(options.seed)) of the output's size, and
//      define the scalar loss L = sum_i w_i * y_i (accumulated in double);
//   2. run backward(dL/dy = w) once and copy the analytic gradients;
//   3. for every entry x of every input and every non-frozen parameter: set x + h and x - h,
//      rerun forward(), and take numeric = (L(x+h) - L(x-h)) / ((x+h) - (x-h)), with the
//      denominator computed from the float values actually stored (so rounding of x +- h in
//      float32 does not bias the quotient); then restore x bit for bit.
//   An entry passes when |analytic - numeric| <= atol + rtol * max(|analytic|, |numeric|).
//
// API
//   auto r = nn::gradcheck(component, forward, backward, {nn::grad_input("x", x, dx), ...}, opt);
//   auto r = nn::gradcheck(forward, backward, {inputs...}, opt);      // no parameters
//   auto r = nn::gradcheck_layer(layer, x, opt);  // layer.forward(const Matrix&) -> Matrix and
//                                                 // layer.backward(const Matrix&) -> Matrix (dx)
//   CHECK_MESSAGE(r.passed, r.summary());
//
//   component  anything with visit_parameters(f) (see parameter.hpp); its non-frozen parameters
//              are perturbed and checked, named by their dotted names.
//   forward()  recomputes and returns the output from the current inputs and parameters: any type
//              with data() and size() over float (Matrix, Tensor4, std::vector<float>), or a
//              plain float/double (a loss). Several outputs: return them concatenated into one
//              flat vector and split the upstream gradient in backward. forward must be a
//              deterministic function of inputs and parameters (side effects that do not change
//              the output, such as BatchNorm running statistics, are fine).
//   backward(const Out& dy)  runs the backward pass for upstream gradient dy (same type and shape
//              as forward's output); it must leave each input's gradient where its grad_input
//              points and accumulate parameter gradients into Parameter::grad.
//   grad_input(name, value, grad)  an input to perturb: value and grad are Matrix, xtensor or any
//              contiguous float container; grad is read after backward, so it may be empty before.
//
// Step and tolerance (float32 components, evaluated in float32; defaults justified)
//   h = step * max(1, |x|) with step = 1e-2. The forward's rounding noise is about u * sqrt(K) *
//   |y| per affected output (u = 6e-8, K the length of the longest reduction, ~1000 here), i.e.
//   ~2e-6 |y|, which the quotient divides by 2h: ~1e-4 of the output scale. The truncation error
//   of central differences is h^2 |f'''| / 6, ~2e-5 for O(1) curvature. So the numeric gradient is
//   good to ~1e-4 on O(1)-scaled problems; rtol = 1e-2 and atol = 1e-3 leave a 10x margin, while
//   real backward bugs (a missing term, a wrong index, a sign, a factor 2) give errors of the
//   order of the gradient itself, far above 1 %. Scale inputs to O(1), or raise atol with the
//   output scale. A smaller step (1e-3) loses accuracy to float rounding; a larger one to curvature.
//
// Kinks (ReLU at 0, SmoothL1 at |d| = beta, ROIAlign at bin edges)
//   An entry whose central difference straddles a kink can fail although the backward is right.
//   Such an entry is excused when the function is visibly non-smooth there (the one-sided
//   differences (L(x+h) - L(x)) / h and (L(x) - L(x-h)) / h disagree beyond the tolerance) and
//   the analytic value lies between those one-sided differences (up to the tolerance): a valid
//   one-sided derivative. A broken backward lies outside them. Excused entries are counted, and
//   the check fails if more than max_kink_fraction of all entries are excused, so a test cannot
//   pass by sitting on kinks.
//
// Large components: max_entries_per_tensor > 0 checks a fixed random subset of that many entries
// of each larger tensor (always including the first and last), to bound the 2 forwards per entry.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <sstream>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/core/random.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/parameter.hpp"

namespace r4d::nn {

struct GradCheckOptions {
    double step = 1e-2;               // h = step * max(1, |x|)
    double rtol = 1e-2;               // relative tolerance
    double atol = 1e-3;               // absolute tolerance
    double max_kink_fraction = 0.1;   // at most this share of entries may be excused as kinks
    std::size_t max_entries_per_tensor = 0;  // 0: check every entry
    bool check_parameters = true;     // false: inputs only
    std::uint64_t seed = 0x6ec;       // seed of the output projection w and of subsampling
};

// One input tensor to perturb. `grad` is called after backward and must return a span of the
// same size as `value`.
struct GradInput {
    std::string name;
    std::span<float> value;
    std::function<std::span<const float>()> grad;
};

template <class T>
GradInput grad_input(std::string name, T& value, const T& grad) {
    return GradInput{std::move(name), std::span<float>(value.data(), static_cast<std::size_t>(value.size())),
                     [&grad] { return std::span<const float>(grad.data(), static_cast<std::size_t>(grad.size())); }};
}

struct GradCheckEntry {
    std::string name;       // input name or dotted parameter name
    std::size_t index = 0;  // flat (row-major) index into the tensor
    double analytic = 0.0;
    double numeric = 0.0;
    double error = 0.0;     // |analytic - numeric|
    double allowed = 0.0;   // atol + rtol * max(|analytic|, |numeric|)
};

struct GradCheckReport {
    bool passed = true;
    std::size_t checked = 0;   // entries compared
    std::size_t failed = 0;    // entries beyond tolerance (and not excused)
    std::size_t excused = 0;   // entries excused as kinks
    double max_kink_fraction = 0.1;
    GradCheckEntry worst;      // largest error / allowed ratio among non-excused entries
    std::vector<GradCheckEntry> failures;  // the first few failing entries

    std::string summary() const {
        std::ostringstream os;
        os.precision(6);
        os << (passed ? "gradcheck passed" : "gradcheck FAILED") << ": " << checked << " entries, " << failed
           << " failed, " << excused << " excused as kinks (limit " << max_kink_fraction * 100.0 << " %)";
        if (checked > 0)
            os << "; worst " << worst.name << "[" << worst.index << "]: analytic " << worst.analytic << " numeric "
               << worst.numeric << " |diff| " << worst.error << " allowed " << worst.allowed;
        for (const auto& f : failures)
            os << "\n  " << f.name << "[" << f.index << "]: analytic " << f.analytic << " numeric " << f.numeric;
        return os.str();
    }
};

// A component without parameters (for pure functions).
struct NoParameters {
    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}
};

namespace detail {

template <class Out>
std::span<const float> flat_view(const Out& y) {
    if constexpr (std::is_arithmetic_v<Out>) {
        static_assert(!std::is_arithmetic_v<Out>, "scalar outputs are handled by the caller");
        return {};
    } else {
        return std::span<const float>(y.data(), static_cast<std::size_t>(y.size()));
    }
}

template <class Out>
double project(const Out& y, const std::vector<double>& w) {
    if constexpr (std::is_arithmetic_v<Out>) {
        return w[0] * static_cast<double>(y);
    } else {
        const auto v = flat_view(y);
        require(v.size() == w.size(), "gradcheck", "forward output changed size from ", w.size(), " to ",
                v.size());
        double s = 0.0;
        for (std::size_t i = 0; i < v.size(); ++i) s += w[i] * static_cast<double>(v[i]);
        return s;
    }
}

template <class Out>
std::size_t output_size(const Out& y) {
    if constexpr (std::is_arithmetic_v<Out>)
        return 1;
    else
        return static_cast<std::size_t>(y.size());
}

template <class Out>
Out upstream_like(const Out& y, const std::vector<double>& w) {
    if constexpr (std::is_arithmetic_v<Out>) {
        return static_cast<Out>(w[0]);
    } else {
        Out dy = y;
        for (std::size_t i = 0; i < w.size(); ++i) dy.data()[i] = static_cast<float>(w[i]);
        return dy;
    }
}

template <class Out>
bool output_finite(const Out& y) {
    if constexpr (std::is_arithmetic_v<Out>) {
        return std::isfinite(static_cast<double>(y));
    } else {
        for (float v : flat_view(y))
            if (!std::isfinite(v)) return false;
        return true;
    }
}

// The entries of a tensor of size n to check: all, or a fixed random subset.
inline std::vector<std::size_t> entries_to_check(std::size_t n, std::size_t limit, Rng& rng) {
    std::vector<std::size_t> idx;
    if (limit == 0 || n <= limit) {
        idx.resize(n);
        for (std::size_t i = 0; i < n; ++i) idx[i] = i;
        return idx;
    }
    idx.push_back(0);
    idx.push_back(n - 1);
    while (idx.size() < limit) idx.push_back(static_cast<std::size_t>(rng.below(n)));
    std::sort(idx.begin(), idx.end());
    idx.erase(std::unique(idx.begin(), idx.end()), idx.end());
    return idx;
}

struct Target {
    std::string name;
    std::span<float> value;
    std::vector<double> analytic;
};

}  // namespace detail

template <class Component, class Forward, class Backward>
GradCheckReport gradcheck(Component& component, Forward&& forward, Backward&& backward,
                          const std::vector<GradInput>& inputs, const GradCheckOptions& opt = {}) {
    using Out = std::decay_t<std::invoke_result_t<Forward&>>;
    constexpr const char* where = "gradcheck";

    // 1-2: analytic gradients for L = sum(w * y).
    zero_grad(component);
    const Out y0 = forward();
    require(detail::output_finite(y0), where, "forward output is not finite");
    Rng rng(opt.seed);
    std::vector<double> w(detail::output_size(y0));
    for (auto& v : w) v = rng.uniform(-1.0, 1.0);
    const double loss0 = detail::project(y0, w);
    backward(detail::upstream_like(y0, w));

    std::vector<detail::Target> targets;
    for (const auto& in : inputs) {
        require(static_cast<bool>(in.grad), where, "input '", in.name, "' has no gradient accessor");
        const auto g = in.grad();
        require(g.size() == in.value.size(), where, "input '", in.name, "': gradient has ", g.size(),
                " entries, value has ", in.value.size());
        targets.push_back({in.name, in.value, std::vector<double>(g.begin(), g.end())});
    }
    if (opt.check_parameters) {
        component.visit_parameters([&](const std::string& name, Parameter& p) {
            if (p.frozen) return;
            require(p.grad.size() == p.value.size(), where, "parameter '", name, "': gradient ",
                    shape_of(p.grad), " vs value ", shape_of(p.value));
            std::span<float> value(p.value.data(), static_cast<std::size_t>(p.value.size()));
            targets.push_back({name, value, std::vector<double>(p.grad.data(), p.grad.data() + p.grad.size())});
        });
    }

    // 3: central differences, entry by entry.
    GradCheckReport report;
    report.max_kink_fraction = opt.max_kink_fraction;
    double worst_ratio = -1.0;
    auto loss_at = [&](float* x, float v) {
        *x = v;
        const Out y = forward();
        require(detail::output_finite(y), where, "forward output is not finite after perturbation");
        return detail::project(y, w);
    };
    for (auto& t : targets) {
        for (std::size_t i : detail::entries_to_check(t.value.size(), opt.max_entries_per_tensor, rng)) {
            float* x = &t.value[i];
            const float x0 = *x;
            const double h = opt.step * std::max(1.0, std::abs(static_cast<double>(x0)));
            const float xp = static_cast<float>(x0 + h);
            const float xm = static_cast<float>(x0 - h);
            const double lp = loss_at(x, xp);
            const double lm = loss_at(x, xm);
            *x = x0;
            const double numeric = (lp - lm) / (static_cast<double>(xp) - static_cast<double>(xm));

            GradCheckEntry e{t.name, i, t.analytic[i], numeric, 0.0, 0.0};
            e.error = std::abs(e.analytic - e.numeric);
            e.allowed = opt.atol + opt.rtol * std::max(std::abs(e.analytic), std::abs(e.numeric));
            ++report.checked;
            if (e.error > e.allowed) {
                const double right = (lp - loss0) / (static_cast<double>(xp) - x0);
                const double left = (loss0 - lm) / (x0 - static_cast<double>(xm));
                const double tol = opt.atol + opt.rtol * std::max(std::abs(left), std::abs(right));
                const bool kink = std::abs(right - left) > tol;
                const bool one_sided = e.analytic >= std::min(left, right) - tol &&
                                       e.analytic <= std::max(left, right) + tol;
                if (kink && one_sided) {
                    ++report.excused;
                    continue;
                }
                ++report.failed;
                if (report.failures.size() < 8) report.failures.push_back(e);
            }
            const double ratio = e.error / e.allowed;
            if (ratio > worst_ratio) {
                worst_ratio = ratio;
                report.worst = e;
            }
        }
    }
    report.passed = report.failed == 0 &&
                    static_cast<double>(report.excused) <= opt.max_kink_fraction * static_cast<double>(report.checked);
    return report;
}

template <class Forward, class Backward>
GradCheckReport gradcheck(Forward&& forward, Backward&& backward, const std::vector<GradInput>& inputs,
                          const GradCheckOptions& opt = {}) {
    NoParameters none;
    return gradcheck(none, std::forward<Forward>(forward), std::forward<Backward>(backward), inputs, opt);
}

// The common case: a layer with Matrix forward(const Matrix&) and Matrix backward(const Matrix&)
// returning the input gradient. x is copied; the layer's parameters are checked too.
template <class Layer>
GradCheckReport gradcheck_layer(Layer& layer, const Matrix& x, const GradCheckOptions& opt = {}) {
    Matrix input = x;
    Matrix dx;
    return gradcheck(
        layer, [&] { return Matrix(layer.forward(input)); },
        [&](const Matrix& dy) { dx = layer.backward(dy); }, {grad_input("x", input, dx)}, opt);
}

}  // namespace r4d::nn
