// ResNet trunks: torchvision names, forward maps and a training step against torch fixtures
// (tools/torch/make_cnn_fixtures.py), gradient checks of residual blocks and a tiny trunk.
#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <limits>
#include <set>

#include <r4d/backbone/resnet.hpp>
#include <r4d/io/safetensors.hpp>
#include <r4d/io/weights.hpp>
#include <r4d/nn/gradcheck.hpp>

#include "../test_util.hpp"

using namespace r4d;
namespace fs = std::filesystem;

namespace {

// $R4D_CNN_FIXTURE_DIR (the torch CTest regenerates the fixtures there), else the committed ones.
fs::path fixture_dir() {
    if (const char* env = std::getenv("R4D_CNN_FIXTURE_DIR"); env && *env) return env;
    return test::source_dir() / "tests" / "fixtures" / "cnn";
}

io::TensorMap read_fixture(const std::string& name) { return io::read_safetensors(fixture_dir() / name).tensors; }

Tensor4 tensor4(const io::TensorData& t) {
    REQUIRE(t.shape.size() == 4);
    Tensor4 out({std::size_t(t.shape[0]), std::size_t(t.shape[1]), std::size_t(t.shape[2]), std::size_t(t.shape[3])});
    std::copy(t.values.begin(), t.values.end(), out.data());
    return out;
}

// max |a - b| / max |b|: the agreement with torch relative to the output scale.
template <class A>
double relative_diff(const A& a, const std::vector<float>& b) {
    REQUIRE(std::size_t(a.size()) == b.size());
    double diff = 0, scale = 1e-30;
    for (std::size_t i = 0; i < b.size(); ++i) {
        diff = std::max(diff, double(std::abs(a.data()[i] - b[i])));
        scale = std::max(scale, double(std::abs(b[i])));
    }
    return diff / scale;
}

constexpr double kTolerance = 1e-4;  // max abs diff relative to the output scale

template <class Model>
void load(Model& model, const io::TensorMap& tensors) {
    io::load_weights(model, tensors, {.ignore = io::names_matching({"fixture."}, {"num_batches_tracked"})});
}

Tensor4 random_map(std::size_t n, std::size_t h, std::size_t w, std::size_t c, Rng& rng, double lo = 0, double hi = 1) {
    Tensor4 t({n, h, w, c});
    for (auto& v : t) v = float(rng.uniform(lo, hi));
    return t;
}

}  // namespace

TEST_CASE("Conv2d and BatchNorm2d (training) against torch autograd") {
    const auto f = read_fixture("conv_autograd.safetensors");
    cnn::Conv2d conv(3, 4, 3, {.stride = 2, .padding = 2, .dilation = 2, .bias = true});
    std::copy(f.at("conv.weight").values.begin(), f.at("conv.weight").values.end(), conv.weight.value.data());
    std::copy(f.at("conv.bias").values.begin(), f.at("conv.bias").values.end(), conv.bias.value.data());
    conv.train(true);
    CHECK(relative_diff(conv.forward(tensor4(f.at("conv.x"))), f.at("conv.y").values) < kTolerance);
    const Tensor4& dx = conv.backward(tensor4(f.at("conv.grad_y")));
    CHECK(relative_diff(dx, f.at("conv.grad_x").values) < kTolerance);
    CHECK(relative_diff(conv.weight.grad, f.at("conv.grad_weight").values) < kTolerance);
    CHECK(relative_diff(conv.bias.grad, f.at("conv.grad_bias").values) < kTolerance);

    cnn::BatchNorm2d bn(5);
    std::copy(f.at("bn.weight").values.begin(), f.at("bn.weight").values.end(), bn.weight.value.data());
    std::copy(f.at("bn.bias").values.begin(), f.at("bn.bias").values.end(), bn.bias.value.data());
    bn.train(true);
    CHECK(relative_diff(bn.forward(tensor4(f.at("bn.x"))), f.at("bn.y").values) < kTolerance);
    CHECK(relative_diff(bn.backward(tensor4(f.at("bn.grad_y"))), f.at("bn.grad_x").values) < kTolerance);
    CHECK(relative_diff(bn.weight.grad, f.at("bn.grad_weight").values) < kTolerance);
    CHECK(relative_diff(bn.bias.grad, f.at("bn.grad_bias").values) < kTolerance);
    CHECK(relative_diff(bn.running_mean.value, f.at("bn.running_mean").values) < kTolerance);
    CHECK(relative_diff(bn.running_var.value, f.at("bn.running_var").values) < kTolerance);
}

TEST_CASE("ResNet-18 stem and layer1 match torchvision in eval mode (folded) and with frozen BatchNorm") {
    const auto f = read_fixture("resnet18_stem_layer1.safetensors");
    backbone::ResNet<18> model({.last_stage = 1});
    CHECK(model.out_channels() == 64);
    CHECK(model.stride() == 4);
    // The names are torchvision's: the strict loader accepts the state dict with nothing missing.
    load(model, f);
    const Tensor4 x = tensor4(f.at("fixture.input"));
    model.forward(x);
    CHECK(relative_diff(model.stage(0), f.at("fixture.stage0").values) < kTolerance);
    CHECK(relative_diff(model.stage(1), f.at("fixture.stage1").values) < kTolerance);

    backbone::ResNet<18> frozen({.last_stage = 1, .frozen_batchnorm = true});
    load(frozen, f);
    frozen.train(true);  // unfolded path: BatchNorm with running statistics
    CHECK(relative_diff(frozen.forward(x), f.at("fixture.stage1").values) < kTolerance);

    CHECK_THROWS_AS(model.stage(2), Error);
    Tensor4 bad = x;
    bad(0, 3, 4, 1) = std::nanf("");
    CHECK_THROWS_AS(model.forward(bad), Error);
}

TEST_CASE("Tiny Bottleneck trunk with a depth channel matches torchvision: eval maps and a training step") {
    const auto f = read_fixture("tiny_bottleneck.safetensors");
    // torchvision Bottlenecks [2, 1, 1, 1] at base width 8 = 64 * 0.125, RGB + depth input.
    cnn::ResNetTrunk<cnn::Bottleneck> model({2, 1, 1, 1},
                                            {.in_channels = 4, .width = 0.125, .last_stage = 4, .input_gradient = true});
    CHECK(model.out_channels() == 256);
    CHECK(model.stride() == 32);
    load(model, f);
    const Tensor4 x = tensor4(f.at("fixture.input"));
    model.forward(x);
    for (int s = 0; s <= 4; ++s) {
        CAPTURE(s);
        CHECK(relative_diff(model.stage(s), f.at("fixture.stage" + std::to_string(s)).values) < kTolerance);
    }

    model.train(true);
    CHECK(relative_diff(model.forward(x), f.at("fixture.train_output").values) < kTolerance);
    nn::zero_grad(model);
    const Tensor4& dx = model.backward(tensor4(f.at("fixture.train_grad_output")));
    CHECK(relative_diff(dx, f.at("fixture.train_grad_input").values) < kTolerance);
    int compared = 0;
    model.visit_parameters([&](const std::string& name, nn::Parameter& p) {
        if (const auto it = f.find("fixture.grad." + name); it != f.end()) {
            CAPTURE(name);
            CHECK(relative_diff(p.grad, it->second.values) < kTolerance);
            ++compared;
        }
        if (const auto it = f.find("fixture.after." + name); it != f.end()) {
            CAPTURE(name);
            CHECK(relative_diff(p.value, it->second.values) < kTolerance);
            ++compared;
        }
    });
    CHECK(compared == 9);
}

TEST_CASE("ResNet builders: torchvision structure and names, widths, strides") {
    backbone::ResNet<50> r50;  // the paper's trunk: layer3, stride 16, 1024 channels
    CHECK(r50.out_channels() == 1024);
    CHECK(r50.stride() == 16);
    const auto names = nn::parameter_names(r50);
    const std::set<std::string> set(names.begin(), names.end());
    for (const char* n : {"conv1.weight", "bn1.running_mean", "layer1.0.conv1.weight", "layer1.0.downsample.0.weight",
                          "layer1.0.downsample.1.weight", "layer3.5.bn3.running_var", "layer2.0.downsample.1.bias"})
        CHECK_MESSAGE(set.count(n), n);
    CHECK(!set.count("layer4.0.conv1.weight"));
    CHECK(!set.count("layer1.1.downsample.0.weight"));
    // torchvision resnet50 up to layer3: 8,543,296 weights (conv + BatchNorm affine).
    CHECK(nn::parameter_count(r50) == 8543296);

    backbone::ResNet<18> r18({.last_stage = 4});
    CHECK(r18.out_channels() == 512);
    CHECK(nn::parameter_count(r18) == 11176512);  // torchvision resnet18 without fc
    backbone::ResNet<34> r34({.width = 0.25, .last_stage = 2});
    CHECK(r34.out_channels() == 32);
    CHECK(r34.stride() == 8);
    CHECK_THROWS_AS(backbone::ResNet<18>({.last_stage = 5}), Error);
}

TEST_CASE("ResNet input: a non-finite value is refused with its flat index, in training and evaluation") {
    cnn::ResNetTrunk<cnn::BasicBlock> model({1, 1, 1, 1}, {.in_channels = 4, .width = 0.125, .last_stage = 1});
    Rng rng(5);
    Tensor4 x = random_map(1, 9, 11, 4, rng);  // 396 values: the last chunk of 16 pixels is partial
    for (const float bad : {std::numeric_limits<float>::infinity(), std::numeric_limits<float>::quiet_NaN()}) {
        x.data()[389] = bad;
        for (const bool training : {false, true}) {
            model.train(training);
            CHECK_THROWS_WITH_AS(model.forward(x), doctest::Contains("non-finite input value at flat index 389"),
                                 Error);
        }
    }
}

TEST_CASE("Gradient checks: BasicBlock, Bottleneck with downsample, tiny trunk in training mode") {
    Rng rng(9);
    cnn::BasicBlock basic(3, 4, 2);  // stride 2: downsample on the shortcut
    cnn::Bottleneck bottleneck(4, 2, 1);  // 4 -> 8 channels: downsample 1x1
    for (cnn::ResidualBlock* block : {static_cast<cnn::ResidualBlock*>(&basic), static_cast<cnn::ResidualBlock*>(&bottleneck)}) {
        block->for_each_unit([&](cnn::ConvBn& u) {
            for (Eigen::Index i = 0; i < u.conv.weight.value.size(); ++i) u.conv.weight.value.data()[i] = float(rng.normal(0, 0.5));
            for (Eigen::Index i = 0; i < u.bn.bias.value.size(); ++i) u.bn.bias.value.data()[i] = float(rng.normal(0, 0.5));
        });
        block->train(true, false);
        Tensor4 x = random_map(2, 5, 6, std::size_t(block == &basic ? 3 : 4), rng, -1, 1);
        Tensor4 dx;
        const auto report = nn::gradcheck(
            *block, [&] { return block->forward(x); }, [&](const Tensor4& dy) { dx = block->backward(dy); },
            {nn::grad_input("x", x, dx)}, {.step = 2e-3});
        CHECK_MESSAGE(report.passed, report.summary());
    }

    backbone::ResNet<18> tiny({.width = 1.0 / 16, .last_stage = 1, .input_gradient = true, .seed = 3});
    tiny.train(true);
    Tensor4 image = random_map(2, 16, 16, 3, rng);
    Tensor4 dimage;
    // Max pool and a ReLU after every layer make the trunk kink-dense: up to 20 % of entries may
    // be excused, each only where the analytic value is a valid one-sided derivative.
    const auto report = nn::gradcheck(
        tiny, [&] { return tiny.forward(image); }, [&](const Tensor4& dy) { dimage = tiny.backward(dy); },
        {nn::grad_input("image", image, dimage)}, {.step = 2e-3, .atol = 3e-3, .max_kink_fraction = 0.2, .max_entries_per_tensor = 16});
    CHECK_MESSAGE(report.passed, report.summary());
}

TEST_CASE("Full ResNet-18 and ResNet-50 (layer3) against torchvision (only where the torch CTest made the files)") {
    const fs::path r18 = fixture_dir() / "resnet18_full.safetensors", r50 = fixture_dir() / "resnet50_layer3.safetensors";
    if (!fs::exists(r18) || !fs::exists(r50)) {
        MESSAGE("full torchvision fixtures absent (ctest -R r4d_test_cnn_torch makes them)");
        return;
    }
    {
        const auto f = io::read_safetensors(r18).tensors;
        backbone::ResNet<18> model({.last_stage = 4});
        load(model, f);
        model.forward(tensor4(f.at("fixture.input")));
        for (int s = 0; s <= 4; ++s) {
            CAPTURE(s);
            CHECK(relative_diff(model.stage(s), f.at("fixture.stage" + std::to_string(s)).values) < kTolerance);
        }
    }
    const auto f = io::read_safetensors(r50).tensors;
    backbone::ResNet<50> model;
    load(model, f);
    model.forward(tensor4(f.at("fixture.input")));
    for (int s = 0; s <= 3; ++s) {
        CAPTURE(s);
        CHECK(relative_diff(model.stage(s), f.at("fixture.stage" + std::to_string(s)).values) < kTolerance);
    }
}
