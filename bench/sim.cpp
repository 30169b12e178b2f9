// Speed of the synthetic world on one core at 640 x 192: the whole frame in memory (scene,
// Cairo rendering, ID buffer, noise, LiDAR, detections), and the whole frame written to disk
// (adds PNG encoding of the image and the depth map, and the text files).
#include <benchmark/benchmark.h>

#include <r4d/sim/dataset.hpp>

#include <filesystem>

namespace {

r4d::sim::WorldSettings settings(int supersample) {
    r4d::sim::WorldSettings cfg;
    cfg.supersample = supersample;
    return cfg;
}

void BM_generate_frame(benchmark::State& state) {
    const auto cfg = settings(int(state.range(0)));
    r4d::sim::Renderer renderer;
    int index = 0;
    for (auto _ : state) benchmark::DoNotOptimize(r4d::sim::generate_frame(cfg, 7, index++, renderer));
    state.counters["frames/s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_generate_frame)->Arg(1)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond);

void BM_generate_and_write_frame(benchmark::State& state) {
    const auto cfg = settings(2);
    const auto root = std::filesystem::temp_directory_path() / "r4d_bench_sim";
    r4d::sim::Renderer renderer;
    int index = 0;
    for (auto _ : state) r4d::sim::write_frame(root, r4d::sim::generate_frame(cfg, 7, index++ % 64, renderer));
    state.counters["frames/s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
    std::filesystem::remove_all(root);
}
BENCHMARK(BM_generate_and_write_frame)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
