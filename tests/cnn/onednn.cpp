// oneDNN inference of the trunk (fp32 and bf16) and the ROI FCs' bf16 matmul against r4d's own
// fp32 code. Where the build has no oneDNN, or the CPU no bf16, the cases say so and skip.
#include <doctest/doctest.h>

#include <r4d/backbone/resnet.hpp>
#include <r4d/cnn/conv2d.hpp>
#include <r4d/nn/gradcheck.hpp>
#include <r4d/nn/linear.hpp>
#include <r4d/nn/onednn.hpp>

#include <limits>

using namespace r4d;

namespace {

// BatchNorm statistics and affines away from the identity, so that folding matters.
template <class Net>
void perturb_batchnorm(Net& net, std::uint64_t seed) {
    Rng rng(seed);
    net.visit_parameters([&](const std::string& name, nn::Parameter& p) {
        const bool bn = name.find(".bn") != std::string::npos || name.rfind("bn1", 0) == 0 ||
                        name.find("downsample.1") != std::string::npos;
        if (!bn) return;
        for (Eigen::Index i = 0; i < p.value.size(); ++i) {
            float& v = p.value.data()[i];
            v = name.find("running_var") != std::string::npos ? 0.5f + float(rng.uniform()) : v + 0.2f * float(rng.normal(0, 1));
        }
    });
}

Tensor4 random_image(std::size_t h, std::size_t w, std::size_t c, std::uint64_t seed) {
    Rng rng(seed);
    Tensor4 x = xt::zeros<float>({std::size_t(1), h, w, c});
    for (std::size_t i = 0; i < x.size(); ++i) x.data()[i] = float(rng.uniform());
    return x;
}

double relative_l2(const Tensor4& a, const Tensor4& b) {
    REQUIRE(a.shape() == b.shape());
    double d = 0, n = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
        d += double(a.data()[i] - b.data()[i]) * double(a.data()[i] - b.data()[i]);
        n += double(b.data()[i]) * double(b.data()[i]);
    }
    return std::sqrt(d / n);
}

bool identical(const Tensor4& a, const Tensor4& b) {
    return a.shape() == b.shape() && std::equal(a.data(), a.data() + a.size(), b.data());
}

#ifdef R4D_HAVE_ONEDNN
template <int Depth>
void check_trunk(double width, int channels) {
    CAPTURE(Depth);
    backbone::ResNet<Depth> net({.in_channels = channels, .width = width, .seed = 4});
    perturb_batchnorm(net, 11);
    const Tensor4 x = random_image(80, 144, std::size_t(channels), 12);
    typename backbone::ResNet<Depth>::Scratch s;
    const Tensor4 reference = std::as_const(net).infer(x, s);

    REQUIRE(net.set_weight_precision(nn::Precision::fp32, nn::Engine::onednn) == nn::Precision::fp32);
    CHECK(net.engine() == nn::Engine::onednn);
    const Tensor4 fp32 = std::as_const(net).infer(x, s);
    CHECK(relative_l2(fp32, reference) < 1e-5);
    CHECK(s.plan->reorders() == 0);  // every layer reads its producer's layout
    // deterministic: again, and in a second scratch (a second plan)
    CHECK(identical(std::as_const(net).infer(x, s), fp32));
    typename backbone::ResNet<Depth>::Scratch other;
    CHECK(identical(std::as_const(net).infer(x, other), fp32));

    if (!onednn::bf16_supported()) {
        MESSAGE("bf16 skipped: this CPU has no AVX512_BF16");
        CHECK(net.set_weight_precision(nn::Precision::bf16) == nn::Precision::fp32);
        return;
    }
    REQUIRE(net.set_weight_precision(nn::Precision::bf16) == nn::Precision::bf16);
    const Tensor4 bf16 = std::as_const(net).infer(x, s);
    // 8 significant bits per operand through every layer: a few per cent, far from a wrong map
    const double err = relative_l2(bf16, reference);
    CHECK_MESSAGE(err < 0.03, "bf16 relative error ", err);
    CHECK(err > 0);  // really another product
    CHECK(identical(std::as_const(net).infer(x, s), bf16));

    // Weights are converted by set_weight_precision: a change shows after calling it again.
    net.visit_parameters([](const std::string& name, nn::Parameter& p) {
        if (name == "bn1.bias") p.value.array() += 1.0f;
    });
    const Tensor4 stale = std::as_const(net).infer(x, s);
    CHECK(identical(stale, bf16));
    net.set_weight_precision(nn::Precision::bf16);
    CHECK(!identical(std::as_const(net).infer(x, s), bf16));

    CHECK(net.set_weight_precision(nn::Precision::fp32) == nn::Precision::fp32);
    CHECK(net.engine() == nn::Engine::reference);
}
#endif

}  // namespace

TEST_CASE("oneDNN trunk: fp32 as the reference, bf16 within a few per cent, no reorders between layers") {
    if (!onednn::available()) {
        MESSAGE("skipped: r4d was built without oneDNN (R4D_ONEDNN=OFF or libdnnl-dev absent)");
        backbone::ResNet<18> net({.width = 0.25});
        CHECK(net.set_weight_precision(nn::Precision::bf16, nn::Engine::onednn) == nn::Precision::fp32);
        CHECK(net.engine() == nn::Engine::reference);
        return;
    }
#ifdef R4D_HAVE_ONEDNN
    check_trunk<18>(0.25, 3);   // BasicBlocks
    check_trunk<50>(0.125, 4);  // Bottlenecks with downsample, a depth channel
#endif
}

TEST_CASE("oneDNN training engine of Conv2d: forward and both gradients equal the reference, pass the gradient check") {
    cnn::Conv2d probe(2, 2, 3);
    if (!onednn::available()) {
        MESSAGE("skipped: r4d was built without oneDNN");
        CHECK_THROWS_WITH_AS(probe.set_engine(nn::Engine::onednn), doctest::Contains("no oneDNN"), Error);
        return;
    }
    struct Case {
        int cin, cout, k, stride, pad, dil;
        bool bias, residual, relu;
    };
    const Case cases[] = {{3, 4, 3, 1, 1, 1, true, false, false}, {2, 3, 3, 2, 1, 1, false, false, false},
                          {3, 2, 3, 1, 2, 2, true, false, false}, {4, 5, 1, 1, 0, 1, true, false, false},
                          {4, 3, 1, 2, 0, 1, false, false, false}, {2, 3, 7, 2, 3, 1, false, false, false},
                          {8, 16, 3, 1, 1, 1, true, true, true}, {3, 4, 1, 2, 1, 1, true, false, false},
                          {3, 2, 1, 1, 1, 1, false, false, true}};
    Rng rng(21);
    for (const Case& c : cases) {
        CAPTURE(c.cin);
        CAPTURE(c.k);
        CAPTURE(c.stride);
        CAPTURE(c.dil);
        CAPTURE(c.residual);
        const cnn::ConvOptions o{.stride = c.stride, .padding = c.pad, .dilation = c.dil, .bias = c.bias};
        cnn::Conv2d ref(c.cin, c.cout, c.k, o), dnn(c.cin, c.cout, c.k, o);
        for (Eigen::Index i = 0; i < ref.weight.value.size(); ++i) ref.weight.value.data()[i] = float(rng.normal(0, 0.5));
        if (c.bias) ref.bias.value.setRandom();
        dnn.weight.value = ref.weight.value;
        if (c.bias) dnn.bias.value = ref.bias.value;
        dnn.set_engine(nn::Engine::onednn);
        CHECK(dnn.engine() == nn::Engine::onednn);
        ref.train(true), dnn.train(true);
        Tensor4 x = random_image(9, 11, std::size_t(c.cin), 5);
        Tensor4 r = ref.forward(x);
        for (auto& v : r) v = float(rng.normal(0, 1));
        const cnn::Epilogue e{.residual = c.residual ? &r : nullptr, .relu = c.relu};
        const Tensor4 y_ref = ref.forward(x, e), y = dnn.forward(x, e);
        CHECK(relative_l2(y, y_ref) < 1e-6);
        Tensor4 dy = y_ref;
        for (auto& v : dy) v = float(rng.normal(0, 1));
        const Tensor4 dx_ref = ref.backward(dy), dx = dnn.backward(dy);
        CHECK(relative_l2(dx, dx_ref) < 1e-6);
        CHECK((dnn.weight.grad - ref.weight.grad).norm() < 1e-5 * ref.weight.grad.norm());
        if (c.bias) CHECK((dnn.bias.grad - ref.bias.grad).norm() < 1e-5 * ref.bias.grad.norm());
        // Gradients accumulate, as the reference's do; a second step is bit for bit the first.
        const Matrix first = dnn.weight.grad;
        CHECK(identical(dnn.forward(x, e), y));
        CHECK(identical(dnn.backward(dy), dx));
        CHECK((dnn.weight.grad - 2 * first).norm() <= 1e-6 * first.norm());
        if (c.residual) continue;  // the finite differences below perturb x only
        dnn.weight.zero_grad();
        if (c.bias) dnn.bias.zero_grad();
        Tensor4 g;
        const auto report = nn::gradcheck(
            dnn, [&] { return dnn.forward(x); }, [&](const Tensor4& d) { g = dnn.backward(d); },
            {nn::grad_input("x", x, g)});
        CHECK_MESSAGE(report.passed, report.summary());
    }
    // A width-8 ResNet's downsample at the 640 x 192 trunk's layer2 input: oneDNN 2.6's strided 1x1
    // backward kernels gave a wrong weight gradient here and overran the heap (glibc aborted at the
    // next free; uxlfoundation/oneDNN#6035). The layer now runs unit-stride primitives on the
    // pixels it reads.
    {
        cnn::Conv2d ref(8, 16, 1, {.stride = 2}), dnn(8, 16, 1, {.stride = 2});
        ref.init_kaiming(rng);
        dnn.weight.value = ref.weight.value;
        dnn.set_engine(nn::Engine::onednn);
        ref.train(true), dnn.train(true);
        const Tensor4 x = random_image(48, 160, 8, 6);
        const Tensor4 y = dnn.forward(x);
        CHECK(relative_l2(y, ref.forward(x)) < 1e-6);
        for (bool input_grad : {false, true}) {
            const Tensor4 dx = dnn.backward(y, input_grad), dx_ref = ref.backward(y, input_grad);
            CHECK(dx.size() == dx_ref.size());
            if (input_grad) CHECK(relative_l2(dx, dx_ref) < 1e-6);
        }
        CHECK((dnn.weight.grad - ref.weight.grad).norm() < 1e-5 * ref.weight.grad.norm());
    }
    // A frozen weight gets no gradient; without the input gradient backward returns an empty map.
    cnn::Conv2d conv(3, 4, 3, {.padding = 1});
    conv.set_engine(nn::Engine::onednn);
    conv.train(true);
    conv.weight.frozen = true;
    const Tensor4 x = random_image(6, 6, 3, 8);
    const Tensor4 y = conv.forward(x);
    CHECK(conv.backward(y, false).size() == 0);
    CHECK(conv.weight.grad.norm() == 0);
    CHECK_THROWS_AS(conv.forward(random_image(6, 6, 2, 8)), Error);
}

TEST_CASE("oneDNN training engine of a ResNet trunk: a training step's gradients equal the reference's, run to run identical") {
    if (!onednn::available()) {
        MESSAGE("skipped: r4d was built without oneDNN");
        return;
    }
    const auto step = [](nn::Engine e, Tensor4* out) {
        backbone::ResNet<18> net({.width = 0.25, .seed = 4});
        net.train(true);
        net.set_training_engine(e);
        CHECK(net.training_engine() == e);
        const Tensor4 x = random_image(64, 96, 3, 12);
        Tensor4 x2 = x;  // batch of one; BatchNorm in training mode
        const Tensor4& y = net.forward(x2);
        *out = y;
        Tensor4 dy = y;
        for (std::size_t i = 0; i < dy.size(); ++i) dy.data()[i] = float(std::sin(0.01 * double(i)));
        net.backward(dy);
        std::vector<Matrix> grads;
        net.visit_parameters([&](const std::string&, nn::Parameter& p) { grads.push_back(p.grad); });
        return grads;
    };
    Tensor4 y_ref, y_dnn, y_again;
    const auto ref = step(nn::Engine::reference, &y_ref);
    const auto dnn = step(nn::Engine::onednn, &y_dnn);
    const auto again = step(nn::Engine::onednn, &y_again);
    CHECK(relative_l2(y_dnn, y_ref) < 1e-5);
    CHECK(identical(y_again, y_dnn));
    REQUIRE(ref.size() == dnn.size());
    double worst = 0;
    for (std::size_t i = 0; i < ref.size(); ++i) {
        if (ref[i].norm() == 0) continue;
        worst = std::max(worst, double((dnn[i] - ref[i]).norm() / ref[i].norm()));
        CHECK(dnn[i] == again[i]);
    }
    CHECK_MESSAGE(worst < 1e-4, "worst relative gradient difference ", worst);
}

TEST_CASE("bf16 training of Conv2d and a ResNet trunk on oneDNN: within bf16's rounding of fp32, deterministic") {
    cnn::Conv2d probe(2, 2, 3);
    CHECK_THROWS_WITH_AS(probe.set_engine(nn::Engine::reference, nn::Precision::bf16), doctest::Contains("bf16 training"), Error);
    if (!onednn::bf16_supported()) {
        MESSAGE("skipped: no bf16 products in this build or on this CPU");
        CHECK_THROWS_AS(probe.set_engine(nn::Engine::onednn, nn::Precision::bf16), Error);
        return;
    }
    Rng rng(5);
    for (const int k : {1, 3}) {
        CAPTURE(k);
        cnn::Conv2d ref(16, 32, k, {.padding = k / 2, .bias = true}), low(16, 32, k, {.padding = k / 2, .bias = true});
        for (Eigen::Index i = 0; i < ref.weight.value.size(); ++i) ref.weight.value.data()[i] = float(rng.normal(0, 0.2));
        ref.bias.value.setRandom();
        low.weight.value = ref.weight.value, low.bias.value = ref.bias.value;
        low.set_engine(nn::Engine::onednn, nn::Precision::bf16);
        CHECK(low.precision() == nn::Precision::bf16);
        ref.train(true), low.train(true);
        const Tensor4 x = random_image(12, 20, 16, 6);
        const Tensor4 y_ref = ref.forward(x), y = low.forward(x);
        const double ey = relative_l2(y, y_ref);
        CHECK_MESSAGE(ey < 1e-2, "bf16 forward relative error ", ey);  // 8 significant bits per operand
        CHECK(ey > 0);                                                  // really another product
        Tensor4 dy = y_ref;
        for (auto& v : dy) v = float(rng.normal(0, 1));
        const Tensor4 dx_ref = ref.backward(dy), dx = low.backward(dy);
        CHECK(relative_l2(dx, dx_ref) < 1e-2);
        CHECK((low.weight.grad - ref.weight.grad).norm() < 1e-2 * ref.weight.grad.norm());
        CHECK((low.bias.grad - ref.bias.grad).norm() < 1e-2 * ref.bias.grad.norm());  // a sum of bf16 gradients
        CHECK(identical(low.forward(x), y));
        CHECK(identical(low.backward(dy), dx));
    }
    // Through fifteen bf16 convolutions (and the ReLU masks their rounding flips) a gradient moves
    // by several per cent: torch's bf16 autocast differs from its fp32 by 4.6 % with BatchNorm
    // frozen and by 40 % in training mode, where BatchNorm's backward subtracts near-equal means
    // (torchvision's ResNet-18 to layer3, 1x3x64x96, the same output gradient). A wrong product or
    // layout would be off by about 100 %.
    const auto step = [](nn::Precision p, bool frozen_bn) {
        backbone::ResNet<18> net({.width = 0.25, .frozen_batchnorm = frozen_bn, .seed = 4});
        net.train(true);
        net.set_training_engine(nn::Engine::onednn, p);
        Tensor4 x = random_image(64, 96, 3, 12);
        const Tensor4& y = net.forward(x);
        Tensor4 dy = y;
        for (std::size_t i = 0; i < dy.size(); ++i) dy.data()[i] = float(std::sin(0.01 * double(i)));
        net.backward(dy);
        std::vector<float> g;
        net.visit_parameters([&](const std::string&, nn::Parameter& q) { g.insert(g.end(), q.grad.data(), q.grad.data() + q.grad.size()); });
        return g;
    };
    const auto error = [](const std::vector<float>& a, const std::vector<float>& b) {
        REQUIRE(a.size() == b.size());
        double d = 0, n = 0;
        for (std::size_t i = 0; i < a.size(); ++i) d += double(b[i] - a[i]) * (b[i] - a[i]), n += double(a[i]) * a[i];
        return std::sqrt(d / n);
    };
    const auto bf16 = step(nn::Precision::bf16, true);
    const double frozen = error(step(nn::Precision::fp32, true), bf16);
    CHECK_MESSAGE(frozen < 0.15, "bf16 trunk gradients (BatchNorm frozen), relative error ", frozen);
    CHECK(frozen > 0);
    CHECK(step(nn::Precision::bf16, true) == bf16);  // deterministic
    const double training = error(step(nn::Precision::fp32, false), step(nn::Precision::bf16, false));
    CHECK_MESSAGE(training < 0.4, "bf16 trunk gradients (BatchNorm training), relative error ", training);
}

TEST_CASE("bf16 ROI FC rows beyond the streaming kernel go to oneDNN's matmul, as close as the kernel") {
    Rng rng(3);
    nn::Linear lin(3000, 70, rng);
    Matrix x = Matrix::Random(40, 3000);
    const Matrix fp32 = lin.forward(x, nn::Keep::none);
    if (lin.set_weight_precision(nn::Precision::bf16) != nn::Precision::bf16) {
        MESSAGE("skipped: no bf16 product in this build or on this CPU");
        return;
    }
    nn::Linear::Scratch s;
    for (Eigen::Index rows : {Eigen::Index(3), nn::Linear::bf16_stream_rows + 1, Eigen::Index(40)}) {
        CAPTURE(rows);
        const Matrix xr = x.topRows(rows);
        const Matrix y = lin.infer(xr, s);
        const double err = (y - fp32.topRows(rows)).norm() / fp32.topRows(rows).norm();
        CHECK(err < 4e-3);
        CHECK(err > 0);
        CHECK(lin.infer(xr, s) == y);  // deterministic
    }
}

TEST_CASE("oneDNN trunk: bad inputs are r4d errors, as on the reference path") {
    backbone::ResNet<18> net({.width = 0.25, .seed = 4});
    if (net.set_weight_precision(nn::Precision::fp32, nn::Engine::onednn) != nn::Precision::fp32 ||
        net.engine() != nn::Engine::onednn) {
        MESSAGE("skipped: r4d was built without oneDNN");
        return;
    }
    backbone::ResNet<18>::Scratch s;
    CHECK(std::as_const(net).infer(random_image(3, 5, 3, 1), s).shape(1) == 1);  // padding keeps a 1 x 1 map
    Tensor4 x = random_image(64, 64, 3, 2);
    x(0, 5, 7, 1) = std::numeric_limits<float>::quiet_NaN();
    CHECK_THROWS_WITH_AS(std::as_const(net).infer(x, s), doctest::Contains("non-finite"), r4d::Error);
    CHECK_THROWS_AS(std::as_const(net).infer(random_image(64, 64, 4, 3), s), r4d::Error);  // 4 channels for 3
    x(0, 5, 7, 1) = 0.5f;
    CHECK(std::as_const(net).infer(x, s).shape(3) == std::size_t(64));  // and it still works after
}
