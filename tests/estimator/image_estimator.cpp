#include <doctest/doctest.h>

#include <r4d/estimator.hpp>
#include <r4d/nn/gradcheck.hpp>
#include <r4d/nn/optim.hpp>

#include <atomic>
#include <functional>
#include <thread>

#include "allocation_counter.hpp"
#include "toy.hpp"

using namespace r4d;

namespace {

using TinyBackbone = backbone::ResNet<18>;
using ImageR4D = Estimator<TinyBackbone, nodes<RoiEmbedding<8, 3>>,
                           edges<SharedReference, UnionEmbedding<8, 3>, GeoDistance<8>>, fusion::Attention<1, 8>,
                           heads<BasicAbsoluteHead<16>, BasicRelativeHead<16>>>;
using Zhu = Estimator<TinyBackbone, nodes<RoiEmbedding<8, 3>>, edges<>, fusion::Mean, heads<BasicAbsoluteHead<16>>>;

TinyBackbone tiny_backbone(int in_channels = 3) {
    return TinyBackbone({.in_channels = in_channels, .width = 0.0625, .last_stage = 2, .seed = 3});
}

Frame with_image(Frame f, Rng& rng) {
    Image img = xt::zeros<float>({static_cast<std::size_t>(f.height), static_cast<std::size_t>(f.width), std::size_t(3)});
    for (auto& v : img) v = static_cast<float>(rng.uniform());
    f.image = img;
    f.depth = xt::zeros<float>({static_cast<std::size_t>(f.height), static_cast<std::size_t>(f.width), std::size_t(1)});
    return f;
}

}  // namespace

TEST_CASE("image estimator: ROI and union embeddings pass the gradient check through the backbone") {
    Rng rng(17);
    std::vector<Frame> frames{with_image(test::toy_frame(rng, 0, 2), rng), with_image(test::toy_frame(rng, 1, 0), rng)};
    std::vector<const Frame*> batch{&frames[0], &frames[1]};
    ImageR4D est({}, tiny_backbone());
    auto loss = [&] { return est.train_step(batch).total; };
    auto backward = [&](double dy) {
        nn::zero_grad(est);
        est.train_step(batch);
        est.visit_parameters([&](const std::string&, nn::Parameter& p) { p.grad *= static_cast<float>(dy); });
    };
    nn::GradCheckOptions opt;
    opt.max_entries_per_tensor = 6;
    opt.step = 1e-3;
    // Thousands of ReLUs and max pools lie between a backbone weight and the loss, so more
    // perturbations than in a small layer cross a kink; such entries are still checked to lie
    // between the one-sided differences, and none may fail outright.
    opt.max_kink_fraction = 0.2;
    const auto report = nn::gradcheck(est, loss, backward, {}, opt);
    CHECK_MESSAGE(report.passed, report.summary());

    const auto p = est.predict(frames[0]);
    REQUIRE(p.size() == 2);
    CHECK(std::isfinite(p[0].distance));
    CHECK(p[0].weights.size() == 2);
}

TEST_CASE("the Zhu & Fang estimator is the target-only composition; a 4-channel backbone needs depth") {
    Rng rng(18);
    Frame f = with_image(test::toy_frame(rng, 0, 2), rng);
    Zhu zhu({}, tiny_backbone());
    CHECK(zhu.predict(f)[0].weights.empty());
    Zhu zhu_lidar({}, tiny_backbone(4));
    CHECK(std::isfinite(zhu_lidar.predict(f)[0].distance));
    f.depth.reset();
    CHECK_THROWS_WITH_AS(zhu_lidar.predict(f), doctest::Contains("depth"), r4d::Error);
    f.image.reset();
    CHECK_THROWS_WITH_AS(zhu.predict(f), doctest::Contains("no image"), r4d::Error);
}

TEST_CASE("image estimator: predict allocates only its results after a warm-up call (r4d's own code)") {
    Rng rng(9);
    ImageR4D est({}, tiny_backbone());
    // oneDNN's primitives allocate a few small blocks inside each call (its argument maps): the
    // promise is r4d's own code's.
    est.set_weight_precision(nn::Precision::fp32, nn::Engine::reference);
    const Frame f = with_image(test::toy_frame(rng, 0, 5, 2), rng);
    CHECK(test::predict_allocations(est, f) == test::result_allocations(f, 3));
}

TEST_CASE("one estimator serves two cameras on two threads with the single-thread results") {
    Rng rng(23);
    ImageR4D est({}, tiny_backbone());
    // A few training steps, so that BatchNorm's running statistics are not the initial ones.
    std::vector<Frame> train{with_image(test::toy_frame(rng, 0, 3), rng), with_image(test::toy_frame(rng, 1, 2), rng)};
    std::vector<const Frame*> batch{&train[0], &train[1]};
    nn::AdamW adam({.lr = 1e-3});
    for (int step = 0; step < 3; ++step) {
        nn::zero_grad(est);
        est.train_step(batch);
        adam.step(est);
    }
    // predict evaluates whatever the mode: the same results in training mode and after train(false)
    // (in training mode on r4d's own code, since the weights change; then on the default engine:
    // equal to float rounding where that is oneDNN).
    const auto in_training_mode = est.predict(train[0]);
    est.train(false);
    const auto in_eval_mode = est.predict(train[0]);
    REQUIRE(in_training_mode.size() == in_eval_mode.size());
    for (std::size_t t = 0; t < in_eval_mode.size(); ++t)
        CHECK(in_training_mode[t].distance == doctest::Approx(in_eval_mode[t].distance).epsilon(1e-5));

    Frame left = with_image(test::toy_frame(rng, 2, 4), rng), right = with_image(test::toy_frame(rng, 3, 6, 3), rng);
    right.camera = Camera::pinhole(420, 420, 150, 50);  // another camera
    const auto expected_left = est.predict(left), expected_right = est.predict(right);
    const auto same = [](const std::vector<TargetPrediction>& a, const std::vector<TargetPrediction>& b) {
        if (a.size() != b.size()) return false;
        for (std::size_t t = 0; t < a.size(); ++t)
            if (a[t].distance != b[t].distance || a[t].weights != b[t].weights || a[t].relative != b[t].relative ||
                a[t].references != b[t].references)
                return false;
        return true;
    };
    std::atomic<int> mismatches{0};
    const auto serve = [&](const Frame& f, const std::vector<TargetPrediction>& expected) {
        for (int i = 0; i < 25; ++i)
            if (!same(est.predict(f), expected)) ++mismatches;
    };
    std::thread a(serve, std::cref(left), std::cref(expected_left));
    std::thread b(serve, std::cref(right), std::cref(expected_right));
    a.join();
    b.join();
    CHECK(mismatches == 0);
    CHECK_FALSE(same(expected_left, expected_right));

    // A workspace of the caller's: the same results, and the graph of its last call.
    ImageR4D::Workspace ws;
    const Frame* one = &right;
    CHECK(same(est.predict(std::span<const Frame* const>(&one, 1), ws)[0], expected_right));
    CHECK(ws.graph().targets() == static_cast<int>(right.targets.size()));
}

TEST_CASE("a frozen backbone keeps its weights and BatchNorm statistics while the rest trains") {
    Rng rng(29);
    std::vector<Frame> train{with_image(test::toy_frame(rng, 0, 3), rng), with_image(test::toy_frame(rng, 1, 2), rng)};
    std::vector<const Frame*> batch{&train[0], &train[1]};
    // The values of the backbone's parameters (in_backbone) or of all the others.
    const auto values = [](ImageR4D& est, bool in_backbone) {
        std::vector<float> v;
        est.visit_parameters([&](const std::string& name, nn::Parameter& p) {
            if ((name.rfind("backbone.", 0) == 0) == in_backbone) v.insert(v.end(), p.value.data(), p.value.data() + p.size());
        });
        return v;
    };
    const auto train_steps = [&](ImageR4D& est) {
        nn::AdamW adam({.lr = 1e-3});
        for (int step = 0; step < 3; ++step) {
            nn::zero_grad(est);
            est.train_step(batch);
            adam.step(est);
        }
    };
    ImageR4D frozen({.freeze_backbone = true}, tiny_backbone()), trained({}, tiny_backbone());
    const auto backbone_before = values(frozen, true), rest_before = values(frozen, false);
    CHECK(values(trained, true) == backbone_before);  // the same start
    train_steps(frozen);
    train_steps(trained);
    CHECK(values(frozen, true) == backbone_before);  // weights and running statistics alike
    CHECK(values(frozen, false) != rest_before);
    CHECK(values(trained, true) != backbone_before);
}

TEST_CASE("fp32 inference runs on the fastest exact engine by default: oneDNN where built in, r4d's own code on request") {
    Rng rng(37);
    ImageR4D est({}, tiny_backbone());
    CHECK(est.inference_engine() == nn::fastest_exact_engine());  // from construction on
    const Frame f = with_image(test::toy_frame(rng, 0, 6, 3), rng);
    const auto fast = est.predict(f);
    CHECK(est.set_weight_precision(nn::Precision::fp32, nn::Engine::reference) == nn::Precision::fp32);
    CHECK(est.inference_engine() == nn::Engine::reference);
    const auto own = est.predict(f);
    REQUIRE(fast.size() == own.size());
    for (std::size_t t = 0; t < own.size(); ++t) CHECK(fast[t].distance == doctest::Approx(own[t].distance).epsilon(1e-4));
    // The choice holds through training (which runs set_training_engine's code) and back.
    est.train(true);
    est.train(false);
    CHECK(est.inference_engine() == nn::Engine::reference);
    CHECK(est.predict(f)[0].distance == own[0].distance);
    est.set_weight_precision(nn::Precision::fp32);
    CHECK(est.inference_engine() == nn::fastest_exact_engine());
    CHECK(est.predict(f)[0].distance == fast[0].distance);  // deterministic
}

TEST_CASE("bf16 inference (oneDNN trunk, bf16 ROI FCs): close to fp32, kept through training and loading") {
    Rng rng(31);
    ImageR4D est({}, tiny_backbone());
    const Frame f = with_image(test::toy_frame(rng, 0, 6, 3), rng);
    const auto fp32 = est.predict(f);
    if (est.set_weight_precision(nn::Precision::bf16) != nn::Precision::bf16) {
        MESSAGE("bf16 skipped: no oneDNN in this build or no AVX512_BF16 on this CPU");
        return;
    }
    CHECK(est.backbone().weight_precision() == nn::Precision::bf16);
    const auto close = [&](const std::vector<TargetPrediction>& p, double tolerance) {
        REQUIRE(p.size() == fp32.size());
        double worst = 0;
        for (std::size_t t = 0; t < p.size(); ++t)
            worst = std::max(worst, std::abs(p[t].distance - fp32[t].distance) / std::abs(fp32[t].distance));
        CAPTURE(worst);
        return worst <= tolerance && worst > 0;
    };
    const auto bf16 = est.predict(f);
    CHECK(close(bf16, 0.02));
    CHECK(est.predict(f)[0].distance == bf16[0].distance);  // deterministic

    // A training step runs in fp32; train(false) converts the new weights again.
    std::vector<const Frame*> batch{&f};
    est.train(true);
    CHECK(est.weight_precision() == nn::Precision::fp32);
    nn::zero_grad(est);
    est.train_step(batch);
    nn::AdamW({.lr = 1e-2}).step(est);
    est.train(false);
    CHECK(est.weight_precision() == nn::Precision::bf16);
    CHECK(est.predict(f)[0].distance != bf16[0].distance);

    // The saved parity sample is fp32's (its tolerance is fp32's), and loading passes it and keeps bf16.
    const auto dir = std::filesystem::temp_directory_path() / "r4d_test_image_bf16";
    std::filesystem::create_directories(dir);
    const auto path = dir / "bf16.safetensors";
    est.save(path);
    ImageR4D loaded({}, tiny_backbone());
    loaded.set_weight_precision(nn::Precision::bf16);
    CHECK(loaded.load(path).sample_checked);
    CHECK(loaded.weight_precision() == nn::Precision::bf16);
    CHECK(loaded.predict(f)[0].distance == est.predict(f)[0].distance);
    std::filesystem::remove_all(dir);
}
