#include <doctest/doctest.h>

#include <r4d/cnn/roi_align.hpp>
#include <r4d/core/random.hpp>
#include <r4d/io/safetensors.hpp>
#include <r4d/nn/gradcheck.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <limits>

#include "../test_util.hpp"

using namespace r4d;
using cnn::RoiAlign;
using cnn::RoiAlignOptions;
using cnn::RoiBox;

namespace {

// torch's NCHW tensor as r4d's channels-last {N, H, W, C}.
Tensor4 nhwc_from_nchw(const io::TensorData& t) {
    const auto n = std::size_t(t.shape[0]), c = std::size_t(t.shape[1]), h = std::size_t(t.shape[2]),
               w = std::size_t(t.shape[3]);
    Tensor4 out = Tensor4::from_shape({n, h, w, c});
    for (std::size_t i = 0; i < n; ++i)
        for (std::size_t k = 0; k < c; ++k)
            for (std::size_t y = 0; y < h; ++y)
                for (std::size_t x = 0; x < w; ++x) out(i, y, x, k) = t.values[((i * c + k) * h + y) * w + x];
    return out;
}

Tensor4 random_map(std::size_t n, std::size_t h, std::size_t w, std::size_t c, std::uint64_t seed) {
    Rng rng(seed);
    Tensor4 t = Tensor4::from_shape({n, h, w, c});
    for (auto& v : t) v = static_cast<float>(rng.normal());
    return t;
}

double max_abs(const float* a, std::size_t n) {
    double m = 0;
    for (std::size_t i = 0; i < n; ++i) m = std::max(m, std::abs(double(a[i])));
    return m;
}

}  // namespace

TEST_CASE("RoiAlign equals torchvision.ops.roi_align, forward and backward") {
    const auto st = io::read_safetensors(test::source_dir() / "tests/fixtures/roi/roi_align.safetensors");
    const Tensor4 features = nhwc_from_nchw(st.tensors.at("input"));
    const auto configs = nlohmann::json::parse(st.metadata.at("configs"));
    REQUIRE(configs.size() == 9);
    const Eigen::Index channels = Eigen::Index(features.shape(3));

    for (std::size_t i = 0; i < configs.size(); ++i) {
        const auto& cfg = configs[i];
        RoiAlignOptions opt;
        opt.output_height = cfg["output_height"];
        opt.output_width = cfg["output_width"];
        opt.spatial_scale = cfg["spatial_scale"];
        opt.sampling_ratio = cfg["sampling_ratio"];
        opt.aligned = cfg["aligned"];
        CAPTURE(cfg.dump());

        const auto& b = st.tensors.at("boxes." + std::to_string(i));
        std::vector<RoiBox> boxes;
        for (std::size_t k = 0; k < std::size_t(b.shape[0]); ++k) {
            const float* r = &b.values[5 * k];
            boxes.emplace_back(std::int64_t(r[0]), r[1], r[2], r[3], r[4]);
        }
        RoiAlign roi(opt);
        const Matrix out = roi.forward(features, boxes);
        REQUIRE(out.rows() == Eigen::Index(boxes.size()));
        REQUIRE(out.cols() == opt.output_height * opt.output_width * channels);
        CHECK(all_finite(out));

        // torchvision's [K, C, PH, PW] output: its flat column is torchvision_column_order()[j].
        const auto& expected = st.tensors.at("output." + std::to_string(i));
        const auto perm = cnn::torchvision_column_order(opt.output_height, opt.output_width, channels);
        Matrix w(out.rows(), out.cols());  // upstream weights of L = sum(w * out), as the script
        double worst = 0;
        for (Eigen::Index k = 0; k < out.rows(); ++k)
            for (Eigen::Index j = 0; j < out.cols(); ++j) {
                const std::size_t flat = std::size_t(k * out.cols() + perm[std::size_t(j)]);
                worst = std::max(worst, std::abs(double(out(k, j)) - expected.values[flat]));
                w(k, j) = static_cast<float>(std::cos(0.37 * double(flat)));
            }
        const double scale = std::max(1.0, max_abs(expected.values.data(), expected.values.size()));
        CHECK(worst <= 1e-5 * scale);

        const Tensor4 grad = roi.backward(w);
        const Tensor4 expected_grad = nhwc_from_nchw(st.tensors.at("grad." + std::to_string(i)));
        REQUIRE(grad.shape() == expected_grad.shape());
        double worst_grad = 0;
        for (std::size_t e = 0; e < grad.size(); ++e)
            worst_grad = std::max(worst_grad, std::abs(double(grad.data()[e]) - expected_grad.data()[e]));
        const double grad_scale = std::max(1.0, max_abs(expected_grad.data(), expected_grad.size()));
        CHECK(worst_grad <= 1e-5 * grad_scale);
    }
}

TEST_CASE("RoiAlign zero-size and outside boxes follow torchvision without NaN") {
    const Tensor4 f = random_map(1, 6, 8, 3, 7);
    RoiAlignOptions opt;
    opt.aligned = true;
    RoiAlign aligned(opt);
    // Aligned, adaptive: a zero-size box has no samples and gives exactly 0.
    const Matrix z = aligned.forward(f, {RoiBox(0, 3, 3, 3, 3)});
    CHECK(z.cwiseAbs().maxCoeff() == 0.0f);
    // Not aligned: widened to 1 x 1, so it reads the map around (3, 3).
    RoiAlign plain;
    const Matrix p = plain.forward(f, {RoiBox(0, 3, 3, 3, 3)});
    CHECK(all_finite(p));
    CHECK(p.cwiseAbs().maxCoeff() > 0.0f);
    // Fully outside (beyond the -1 / H, W limits): every sample is dropped.
    const Matrix o = plain.forward(f, {RoiBox(0, 20, 20, 30, 30), RoiBox(0, -9, -9, -2, -2)});
    CHECK(o.cwiseAbs().maxCoeff() == 0.0f);
}

TEST_CASE("RoiAlign on a constant map returns the constant inside the map") {
    Tensor4 f = Tensor4::from_shape({2, 9, 11, 4});
    f.fill(2.5f);
    RoiAlignOptions opt;
    opt.sampling_ratio = 2;
    opt.output_height = 3;
    opt.output_width = 5;
    RoiAlign roi(opt);
    const Matrix out = roi.forward(f, cnn::rois_per_image({{Box2D(1, 1, 8, 6)}, {Box2D(0, 0, 11, 9), Box2D(2, 3, 4, 5)}}));
    REQUIRE(out.rows() == 3);
    CHECK(out.cols() == 3 * 5 * 4);
    CHECK((out.array() - 2.5f).abs().maxCoeff() < 1e-6f);
}

TEST_CASE("RoiAlign backward passes the generic gradient checker") {
    for (const bool aligned : {false, true})
        for (const int sr : {-1, 2}) {
            CAPTURE(aligned);
            CAPTURE(sr);
            Tensor4 f = random_map(2, 5, 6, 3, 11);
            Tensor4 df;
            RoiAlignOptions opt;
            opt.output_height = 2;
            opt.output_width = 3;
            opt.spatial_scale = 0.5f;
            opt.aligned = aligned;
            opt.sampling_ratio = sr;
            RoiAlign roi(opt);
            const std::vector<RoiBox> boxes = {RoiBox(0, 1.3f, 0.7f, 9.1f, 8.2f), RoiBox(1, -2, 5, 6, 12.5f),
                                               RoiBox(1, 4, 4, 4, 4), RoiBox(0, 8, 1, 13, 4)};
            const auto report = nn::gradcheck([&] { return roi.forward(f, boxes); },
                                              [&](const Matrix& dy) { df = roi.backward(dy); },
                                              {nn::grad_input("features", f, df)});
            CHECK_MESSAGE(report.passed, report.summary());
            CHECK(report.checked == f.size());
        }
}

TEST_CASE("RoiAlign backward accumulates and checks shapes") {
    const Tensor4 f = random_map(1, 4, 4, 2, 3);
    RoiAlign roi;
    const Matrix out = roi.forward(f, {RoiBox(0, 0, 0, 3, 3)});
    const Matrix g = Matrix::Ones(out.rows(), out.cols());
    Tensor4 acc = roi.backward(g);
    const Tensor4 once = acc;
    roi.backward(g, acc);
    CHECK(once(0, 1, 1, 1) > 0.5f);
    CHECK(std::abs(acc(0, 1, 1, 1) - 2 * once(0, 1, 1, 1)) < 1e-5f * once(0, 1, 1, 1));
    CHECK_THROWS_WITH_AS(roi.backward(Matrix::Ones(1, out.cols() + 1)), doctest::Contains("does not match"),
                         r4d::Error);
    Tensor4 wrong = Tensor4::from_shape({1, 4, 4, 3});
    CHECK_THROWS_WITH_AS(roi.backward(g, wrong), doctest::Contains("feature gradient shape"), r4d::Error);
}

TEST_CASE("RoiAlign rejects bad boxes and options") {
    const Tensor4 f = random_map(2, 4, 4, 2, 5);
    RoiAlign roi;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    CHECK_THROWS_WITH_AS(roi.forward(f, {RoiBox(0, 0, 0, 1, 1), RoiBox(0, 0, nan, 1, 1)}),
                         doctest::Contains("box 1 has a non-finite corner"), r4d::Error);
    CHECK_THROWS_WITH_AS(roi.forward(f, {RoiBox(2, 0, 0, 1, 1)}), doctest::Contains("image 2 of a batch of 2"),
                         r4d::Error);
    CHECK_THROWS_WITH_AS(roi.forward(f, {RoiBox(-1, 0, 0, 1, 1)}), doctest::Contains("image -1"), r4d::Error);
    RoiAlignOptions bad;
    bad.spatial_scale = 0;
    CHECK_THROWS_AS(RoiAlign{bad}, r4d::Error);
    bad = {};
    bad.output_width = 0;
    CHECK_THROWS_AS(RoiAlign{bad}, r4d::Error);
    CHECK(roi.forward(f, std::vector<RoiBox>{}).rows() == 0);
}

TEST_CASE("torchvision column order permutes FC weights onto channels-last crops") {
    const int ph = 2, pw = 3;
    const Eigen::Index c = 4;
    const auto perm = cnn::torchvision_column_order(ph, pw, c);
    REQUIRE(perm.size() == 24);
    CHECK(perm[1] == 6);   // (ph 0, pw 0, c 1) is torchvision's (c 1, ph 0, pw 0)
    CHECK(perm[4] == 1);   // (ph 0, pw 1, c 0)
    CHECK(perm[12] == 3);  // (ph 1, pw 0, c 0)
    Rng rng(9);
    Matrix w(3, 24);
    RowVector crop_r4d(24), crop_torch(24);
    for (Eigen::Index i = 0; i < w.size(); ++i) w.data()[i] = float(rng.normal());
    for (int y = 0; y < ph; ++y)
        for (int x = 0; x < pw; ++x)
            for (Eigen::Index k = 0; k < c; ++k) {
                const float v = float(rng.normal());
                crop_r4d((y * pw + x) * c + k) = v;
                crop_torch((k * ph + y) * pw + x) = v;
            }
    const Matrix wr = cnn::permute_torchvision_columns(w, ph, pw, c);
    CHECK(((wr * crop_r4d.transpose()) - (w * crop_torch.transpose())).cwiseAbs().maxCoeff() < 1e-5f);
    CHECK_THROWS_AS(cnn::permute_torchvision_columns(Matrix(3, 23), ph, pw, c), r4d::Error);
}
