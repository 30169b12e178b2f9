// Speed of a streamed frame (r4d::Stream): geometry R4D with the tracks' own past as references
// (models::GeometryTemporalR4D), one thread, 10 targets each with two LiDAR measurements of its
// track in the history and 5 LiDAR references of the frame. Issue 32 asks for at most 1 ms.
#include <benchmark/benchmark.h>

#include <r4d/models.hpp>
#include <r4d/stream/stream.hpp>

namespace {

using namespace r4d;

StreamFrame frame_at(int index, int targets) {
    StreamFrame f;
    f.id = std::to_string(index);
    f.time = index * 0.1;
    f.camera = Camera::pinhole(370, 370, 320, 90);
    f.width = 640, f.height = 192;
    for (int t = 0; t < targets; ++t) {
        const double d = 45 + 12 * t + 0.3 * index, h = 370 * 1.5 / d, w = 370 * 1.7 / d, cx = 60 + 55 * t;
        f.targets.push_back({Box2D(cx - w / 2, 100 - h, cx + w / 2, 100), "Car", std::nullopt, t});
        if (index < 2)  // the tracks' LiDAR past: measured in the first two frames
            f.measurements.push_back({t, Box2D(cx - 2 * w, 100 - 4 * h, cx + 2 * w, 100), Eigen::Vector3d(0, 1.6, d / 4),
                                      "Car", 0.9});
    }
    for (int r = 0; r < 5; ++r) {
        const double d = 10 + 6 * r, h = 370 * 1.5 / d, cx = 80 + 110 * r;
        f.references.push_back({Box2D(cx - h / 2, 120 - h, cx + h / 2, 120), d, ReferenceKind::lidar, 1.0, "Car"});
    }
    return f;
}

void StreamedFrame(benchmark::State& state) {
    EstimatorOptions options;
    options.threads = 1;
    const models::GeometryTemporalR4D model(options);
    // The measured past stays within reach however many frames the benchmark runs.
    Stream<models::GeometryTemporalR4D> stream(model, {.history = {.max_age = 1e5}, .own_estimates = false});
    const int targets = int(state.range(0));
    int index = 0;
    for (; index < 2; ++index) stream.push(frame_at(index, targets));
    for (auto _ : state) {
        state.PauseTiming();
        const StreamFrame f = frame_at(index++, targets);
        state.ResumeTiming();
        benchmark::DoNotOptimize(stream.push(f));
    }
    state.counters["references"] = double(stream.last_frame().references.size());
}

}  // namespace

BENCHMARK(StreamedFrame)->ArgName("targets")->Arg(1)->Arg(10)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
