// Speed of a streamed frame (r4d::Stream): geometry R4D with the tracks' own past as references
// (models::GeometryTemporalR4D), one thread, 10 targets, each with what TrackHistoryOptions{}
// keeps of its track (8 LiDAR measurements and the model's own 8 latest estimates), and 5 LiDAR
// references of the frame. The stream holds its steady state: 30 s of each track's estimates at
// 10 Hz, from which TrackHistory chooses every frame. Issue 32 asks for at most 1 ms.
#include <benchmark/benchmark.h>

#include <r4d/models.hpp>
#include <r4d/stream/stream.hpp>

namespace {

using namespace r4d;

constexpr int measured_frames = TrackHistoryOptions{}.measured;

StreamFrame frame_at(int index, int targets) {
    StreamFrame f;
    f.id = std::to_string(index);
    f.time = index * 0.1;
    f.camera = Camera::pinhole(370, 370, 320, 90);
    f.width = 640, f.height = 192;
    for (int t = 0; t < targets; ++t) {
        const double d = 45 + 12 * t + 0.3 * (index % 200), h = 370 * 1.5 / d, w = 370 * 1.7 / d, cx = 60 + 55 * t;
        f.targets.push_back({Box2D(cx - w / 2, 100 - h, cx + w / 2, 100), "Car", std::nullopt, t});
        if (index % 200 < measured_frames)  // the tracks' LiDAR past: measured every 20 s, kept 30 s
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
    Stream<models::GeometryTemporalR4D> stream(model);
    const int targets = int(state.range(0));
    const int steady = int(TrackHistoryOptions{}.max_age * 10) + 1;  // frames until the oldest are forgotten
    int index = 0;
    for (; index < steady; ++index) stream.push(frame_at(index, targets));
    for (auto _ : state) {
        state.PauseTiming();
        const StreamFrame f = frame_at(index++, targets);
        state.ResumeTiming();
        benchmark::DoNotOptimize(stream.push(f));
    }
    state.counters["references"] = double(stream.last_frame().references.size());
    state.counters["held"] = double(stream.observations());
}

}  // namespace

BENCHMARK(StreamedFrame)->ArgName("targets")->Arg(1)->Arg(10)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
