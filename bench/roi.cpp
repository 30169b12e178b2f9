// ROIAlign on the paper's feature map: ResNet-50 layer3 of a KITTI image (384 x 1248 at stride 16
// gives 24 x 78, 1024 channels, channels-last), 7 x 7 crops, adaptive sampling, aligned, for 1, 10,
// 50 and 200 boxes of KITTI-like sizes. Reports time per box as the counter "time_per_box" (CPU time).
#include <benchmark/benchmark.h>

#include <r4d/cnn/roi_align.hpp>
#include <r4d/core/random.hpp>

#include <vector>

namespace {

r4d::Tensor4 layer3_map() {
    r4d::Rng rng(1);
    r4d::Tensor4 f = r4d::Tensor4::from_shape({1, 24, 78, 1024});
    for (auto& v : f) v = static_cast<float>(rng.uniform(-1.0, 1.0));
    return f;
}

// Boxes of 16-400 px width and 16-200 px height inside a 1248 x 384 image.
std::vector<r4d::cnn::RoiBox> kitti_boxes(int n) {
    r4d::Rng rng(2);
    std::vector<r4d::cnn::RoiBox> boxes;
    for (int i = 0; i < n; ++i) {
        const double w = rng.uniform(16, 400), h = rng.uniform(16, 200);
        const double x = rng.uniform(0, 1248 - w), y = rng.uniform(0, 384 - h);
        boxes.emplace_back(0, float(x), float(y), float(x + w), float(y + h));
    }
    return boxes;
}

r4d::cnn::RoiAlignOptions paper_options() {
    r4d::cnn::RoiAlignOptions opt;
    opt.spatial_scale = 1.0f / 16;
    opt.aligned = true;
    return opt;
}

void BM_RoiAlignForward(benchmark::State& state) {
    const auto features = layer3_map();
    const auto boxes = kitti_boxes(static_cast<int>(state.range(0)));
    r4d::cnn::RoiAlign roi(paper_options());
    r4d::Matrix out;  // reused across calls, as in predict
    for (auto _ : state) {
        roi.forward(features, boxes, out);
        benchmark::DoNotOptimize(out.data());
    }
    state.counters["time_per_box"] = benchmark::Counter(
        static_cast<double>(boxes.size()), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

void BM_RoiAlignBackward(benchmark::State& state) {
    const auto features = layer3_map();
    const auto boxes = kitti_boxes(static_cast<int>(state.range(0)));
    r4d::cnn::RoiAlign roi(paper_options());
    const r4d::Matrix grad_out = r4d::Matrix::Ones(static_cast<Eigen::Index>(boxes.size()), roi.output_columns(1024));
    roi.forward(features, boxes);
    r4d::Tensor4 grad = r4d::Tensor4::from_shape(features.shape());
    grad.fill(0.0f);
    for (auto _ : state) {
        roi.backward(grad_out, grad);
        benchmark::DoNotOptimize(grad.data());
    }
    state.counters["time_per_box"] = benchmark::Counter(
        static_cast<double>(boxes.size()), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

}  // namespace

BENCHMARK(BM_RoiAlignForward)->Arg(1)->Arg(10)->Arg(50)->Arg(200)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RoiAlignBackward)->Arg(1)->Arg(10)->Arg(50)->Arg(200)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
