// An installed r4d's user: geometry-only R4D on a KITTI root, trained, saved, reloaded, predicted.
#include <r4d/data/frames.hpp>
#include <r4d/models/recipes.hpp>
#include <r4d/train/trainer.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: consumer KITTI_ROOT OUT_DIR\n");
        return 2;
    }
    try {
        const std::filesystem::path root = argv[1], out = argv[2];
        const std::vector<r4d::Frame> frames = r4d::data::load_frames(root, "sample");
        r4d::train::TrainerOptions recipe = r4d::models::kitti_geometry_recipe();
        recipe.epochs = 3;
        recipe.progress = r4d::train::TrainerOptions::Progress::never;
        r4d::models::GeometryR4D trained;
        r4d::train::Trainer<r4d::models::GeometryR4D>(recipe).fit(trained, frames);
        std::filesystem::create_directories(out);
        trained.save(out / "consumer.safetensors");

        r4d::models::GeometryR4D loaded;
        loaded.load(out / "consumer.safetensors");
        std::size_t targets = 0;
        for (const r4d::Frame& f : frames) {
            const auto a = trained.predict(f), b = loaded.predict(f);
            for (std::size_t t = 0; t < a.size(); ++t, ++targets)
                if (!(std::isfinite(b[t].distance) && b[t].distance == a[t].distance)) {
                    std::fprintf(stderr, "consumer: frame %s target %zu: %g after reload, %g before\n", f.id.c_str(), t,
                                 b[t].distance, a[t].distance);
                    return 1;
                }
        }
        std::printf("consumer: %zu frames, %zu targets predicted identically after save and load\n", frames.size(),
                    targets);
        return targets > 0 ? 0 : 1;
    } catch (const r4d::Error& e) {
        std::fprintf(stderr, "consumer: %s\n", e.what());
        return 1;
    }
}
