// CNN backend benchmarks: the machine's SGEMM peak, the convolutions' GEMM shapes, each ResNet-50
// stage and whole trunks at KITTI size (1 x 3 x 384 x 1248) and a small training size. Every
// figure carries GFLOP/s and its share of the peak measured in this binary ("peak_share").
// Threads: $R4D_THREADS (effective only when built with -fopenmp; see nn/threads.hpp).
//   bench_cnn --benchmark_filter=Trunk
#include <benchmark/benchmark.h>

#include <ctime>
#include <cstdlib>

#include <r4d/backbone/resnet.hpp>
#include <r4d/cnn.hpp>
#include <r4d/nn/threads.hpp>

using namespace r4d;

namespace {

int threads_from_env() {
    const char* env = std::getenv("R4D_THREADS");
    return nn::set_threads(env ? std::atoi(env) : 1);
}
const int kThreads = threads_from_env();

Matrix random_matrix(Eigen::Index r, Eigen::Index c) { return Matrix::Random(r, c); }

// The best of a few 2048^3 GEMMs, in GFLOP/s per CPU-second: the reference for every
// "peak_share". Like Google Benchmark's rates, it uses CPU time (the 2-core machine is shared, and
// wall time then measures the neighbours too).
double sgemm_peak() {
    static const double peak = [] {
        const Eigen::Index n = 2048;
        const Matrix a = random_matrix(n, n), b = random_matrix(n, n);
        Matrix c(n, n);
        double best = 0;
        for (int i = 0; i < 4; ++i) {
            const std::clock_t t0 = std::clock();
            c.noalias() = a * b;
            const double s = double(std::clock() - t0) / CLOCKS_PER_SEC;
            best = std::max(best, 2.0 * n * n * n / s * 1e-9);
        }
        benchmark::DoNotOptimize(c.data());
        return best;
    }();
    return peak;
}

void report(benchmark::State& state, double flops_per_iteration) {
    const double gflops = flops_per_iteration * double(state.iterations()) * 1e-9;
    state.counters["GFLOPs"] = benchmark::Counter(gflops, benchmark::Counter::kIsRate);
    // share of peak: rate / peak, computed from the same timer
    state.counters["peak_share"] = benchmark::Counter(gflops / sgemm_peak(), benchmark::Counter::kIsRate);
    state.counters["threads"] = kThreads;
}

void SgemmPeak(benchmark::State& state) {
    const Eigen::Index n = state.range(0);
    const Matrix a = random_matrix(n, n), b = random_matrix(n, n);
    Matrix c(n, n);
    for (auto _ : state) {
        c.noalias() = a * b;
        benchmark::DoNotOptimize(c.data());
    }
    report(state, 2.0 * double(n) * n * n);
}
BENCHMARK(SgemmPeak)->Arg(2048)->Unit(benchmark::kMillisecond);

// The GEMMs of ResNet-50's convolutions at KITTI size: rows (output pixels) x depth (k*k*Cin) x Cout.
void ConvGemm(benchmark::State& state) {
    const Eigen::Index m = state.range(0), k = state.range(1), n = state.range(2);
    const Matrix a = random_matrix(m, k), b = random_matrix(k, n);
    Matrix c(m, n);
    for (auto _ : state) {
        c.noalias() = a * b;
        benchmark::DoNotOptimize(c.data());
    }
    report(state, 2.0 * double(m) * k * n);
}
BENCHMARK(ConvGemm)
    ->ArgNames({"rows", "depth", "cout"})
    ->Args({119808, 147, 64})    // stem 7x7/2
    ->Args({29952, 64, 64})      // layer1 1x1 reduce (first block)
    ->Args({29952, 576, 64})     // layer1 3x3
    ->Args({29952, 64, 256})     // layer1 1x1 expand
    ->Args({29952, 256, 64})     // layer1 1x1 reduce
    ->Args({7488, 1152, 128})    // layer2 3x3
    ->Args({7488, 128, 512})     // layer2 1x1 expand
    ->Args({1872, 2304, 256})    // layer3 3x3
    ->Args({1872, 1024, 256})    // layer3 1x1 reduce
    ->Args({1872, 256, 1024})    // layer3 1x1 expand
    ->Unit(benchmark::kMillisecond);

Tensor4 random_image(std::size_t n, std::size_t h, std::size_t w) {
    Tensor4 x({n, h, w, 3});
    Rng rng(1);
    for (auto& v : x) v = float(rng.uniform());
    return x;
}

// One Conv2d layer (im2col + GEMM + epilogue) at KITTI size, eval mode.
void Conv2dLayer(benchmark::State& state) {
    const int cin = int(state.range(0)), k = int(state.range(1)), h = int(state.range(2)), w = int(state.range(3));
    cnn::Conv2d conv(cin, cin, k, {.padding = k / 2, .bias = true});
    Tensor4 x({1, std::size_t(h), std::size_t(w), std::size_t(cin)});
    x.fill(0.5f);
    for (auto _ : state) benchmark::DoNotOptimize(conv.forward(x, {.relu = true}).data());
    report(state, conv.last_forward_flops());
}
BENCHMARK(Conv2dLayer)->ArgNames({"c", "k", "h", "w"})->Args({64, 3, 96, 312})->Args({256, 3, 24, 78})->Args({256, 1, 24, 78})->Unit(benchmark::kMillisecond);

// Each stage of the ResNet-50 trunk at KITTI size, eval (folded) mode.
void ResNet50Stage(benchmark::State& state) {
    static backbone::ResNet<50> model;
    static const Tensor4 image = random_image(1, 384, 1248);
    static const bool warmed = (model.forward(image), true);
    (void)warmed;
    const int s = int(state.range(0));
    const Tensor4 input = s == 0 ? image : model.stage(s - 1);
    for (auto _ : state) benchmark::DoNotOptimize(model.forward_stage(s, input).data());
    report(state, model.last_forward_flops(s));
}
BENCHMARK(ResNet50Stage)->ArgName("stage")->DenseRange(0, 3)->Unit(benchmark::kMillisecond);

// Whole trunks (to layer3) in eval mode: depth, height, width.
template <int Depth>
void Trunk(benchmark::State& state) {
    backbone::ResNet<Depth> model;
    const Tensor4 image = random_image(1, std::size_t(state.range(0)), std::size_t(state.range(1)));
    model.forward(image);  // first touch of the buffers
    for (auto _ : state) benchmark::DoNotOptimize(model.forward(image).data());
    report(state, model.last_forward_flops());
}
BENCHMARK_TEMPLATE(Trunk, 18)->ArgNames({"h", "w"})->Args({384, 1248})->Args({128, 416})->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(Trunk, 50)->ArgNames({"h", "w"})->Args({384, 1248})->Args({128, 416})->Unit(benchmark::kMillisecond);

// A training step (forward + backward, BatchNorm in training mode) at a small training size:
// batch 2 x 128 x 416, width multiplier as given (x 1/100); the convolutions on r4d's own code
// (engine 0), oneDNN's in fp32 (engine 1, where built in) or in bf16 (engine 2: bf16 products,
// fp32 sums; where the CPU has them).
template <int Depth>
void TrainStep(benchmark::State& state) {
    backbone::ResNet<Depth> model({.width = double(state.range(0)) / 100.0});
    model.train(true);
    if (state.range(1) == 1 && !onednn::available()) return state.SkipWithError("this build has no oneDNN");
    if (state.range(1) == 2 && !onednn::bf16_supported()) return state.SkipWithError("no bf16 products here");
    if (state.range(1) > 0)
        model.set_training_engine(nn::Engine::onednn, state.range(1) == 2 ? nn::Precision::bf16 : nn::Precision::fp32);
    const Tensor4 image = random_image(2, 128, 416);
    Tensor4 grad;
    double flops = 0;
    const auto step = [&] {
        const Tensor4& y = model.forward(image);
        flops = model.last_forward_flops();
        grad.resize(y.shape());
        grad.fill(1e-3f);
        benchmark::DoNotOptimize(model.backward(grad).data());
    };
    step();  // first touch of the buffers, and oneDNN's primitives made
    for (auto _ : state) step();
    report(state, 3.0 * flops);  // backward: input and weight gradients, 2x the forward's GEMMs
}
BENCHMARK_TEMPLATE(TrainStep, 18)
    ->ArgNames({"width_pct", "engine"})
    ->ArgsProduct({{25, 100}, {0, 1, 2}})
    ->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(TrainStep, 50)->ArgNames({"width_pct", "engine"})->ArgsProduct({{100}, {0, 1, 2}})->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
