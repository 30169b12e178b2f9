// oneDNN inference of the trunk (fp32 and bf16) and the ROI FCs' bf16 matmul against r4d's own
// fp32 code. Where the build has no oneDNN, or the CPU no bf16, the cases say so and skip.
#include <doctest/doctest.h>

#include <r4d/backbone/resnet.hpp>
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

TEST_CASE("bf16 ROI FC rows beyond the streaming kernel go to oneDNN's matmul, as close as the kernel") {
    Rng rng(3);
    nn::Linear lin(3000, 70, rng);
    Matrix x = Matrix::Random(40, 3000);
    const Matrix fp32 = lin.forward(x, false);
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
