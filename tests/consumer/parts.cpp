// An installed r4d's optional parts: the synthetic world (Cairo) and the SVR baseline (libsvm).
#include <r4d/baselines/svr.hpp>
#include <r4d/data/frames.hpp>
#include <r4d/sim/dataset.hpp>

#include <cstdio>
#include <filesystem>

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: consumer_parts OUT_DIR\n");
        return 2;
    }
    try {
        const std::filesystem::path world = std::filesystem::path(argv[1]) / "world";
        r4d::sim::WorldSettings settings;
        settings.width = 160, settings.height = 48;
        r4d::sim::write_dataset(world, settings, 3, 12, 0.25);
        const auto frames = r4d::data::load_frames(world, "train");
        r4d::baselines::SVR svr;
        svr.fit(frames);
        const r4d::Frame* first = &frames.front();
        const auto predictions = svr.predict(std::span<const r4d::Frame* const>(&first, 1)).front();
        std::printf("consumer_parts: %zu frames of a written world, SVR predicts %.1f m for a target at %.1f m\n",
                    frames.size(), predictions.front().distance, *frames.front().targets.front().distance);
        return 0;
    } catch (const r4d::Error& e) {
        std::fprintf(stderr, "consumer_parts: %s\n", e.what());
        return 1;
    }
}
