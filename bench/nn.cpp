// Linear and MLP forward + backward at the sizes of the R4D head: batch 1..512, the geo-distance
// MLP 13 -> 256 (three Linear + LayerNorm + ReLU blocks) and the 1024-wide layers, including the
// Linear on a concatenation of three 1024-d embeddings (3072 -> 1024).
#include <benchmark/benchmark.h>

#include "r4d/nn.hpp"

namespace {

r4d::Matrix random_input(Eigen::Index rows, Eigen::Index cols, r4d::Rng& rng) {
    r4d::Matrix m(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.uniform(-1.0, 1.0));
    return m;
}

template <class Layer>
void run(benchmark::State& state, Layer& layer, Eigen::Index in, Eigen::Index out, double flops_per_row) {
    r4d::Rng rng(1);
    const Eigen::Index batch = state.range(0);
    const r4d::Matrix x = random_input(batch, in, rng), dy = random_input(batch, out, rng);
    for (auto _ : state) {
        benchmark::DoNotOptimize(layer.forward(x).data());
        benchmark::DoNotOptimize(layer.backward(dy).data());
        benchmark::ClobberMemory();
    }
    state.counters["GFLOP/s"] = benchmark::Counter(flops_per_row * static_cast<double>(batch),
                                                   benchmark::Counter::kIsIterationInvariantRate,
                                                   benchmark::Counter::kIs1000);
    state.counters["rows/s"] = benchmark::Counter(static_cast<double>(batch), benchmark::Counter::kIsIterationInvariantRate);
}

// forward + backward of one Linear: 3 GEMMs of 2 * in * out flops per row.
double linear_flops(Eigen::Index in, Eigen::Index out) { return 6.0 * static_cast<double>(in * out); }

void BM_Linear(benchmark::State& state) {
    const Eigen::Index in = state.range(1), out = state.range(2);
    r4d::Rng rng(2);
    r4d::nn::Linear lin(in, out, rng);
    run(state, lin, in, out, linear_flops(in, out));
}

void BM_MLP(benchmark::State& state) {
    const Eigen::Index in = state.range(1), width = state.range(2);
    r4d::Rng rng(3);
    r4d::nn::MLP<> mlp({in, width, width, width}, rng);
    run(state, mlp, in, width, linear_flops(in, width) + 2.0 * linear_flops(width, width));
}

void batches(benchmark::internal::Benchmark* b, std::vector<std::pair<long, long>> shapes) {
    for (auto [in, out] : shapes)
        for (long batch : {1, 8, 64, 512}) b->Args({batch, in, out});
}

}  // namespace

BENCHMARK(BM_Linear)->Apply([](auto* b) { batches(b, {{13, 256}, {1024, 1024}, {3072, 1024}}); })->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_MLP)->Apply([](auto* b) { batches(b, {{13, 256}, {1024, 1024}}); })->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
