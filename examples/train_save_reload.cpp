// train_save_reload: a composed estimator trained on a small synthetic world, saved, reloaded in
// a fresh estimator of the same type, and shown to predict the same distances.
//
//   train_save_reload [DIR]     DIR: where the world and the model file go (default: a folder
//                               under the system's temporary directory)
//
// The composition is spelled out here: geometry only (no backbone, no images), the target's box
// size and class as its node, the reference's own embedding and the ratio cues between target and
// reference as pair features, attention fusion, an absolute and a relative head. Training, saving
// and loading are the same calls for every composition. This one is the type r4d::models names
// GeometryR4D, so its file also opens with models::open, which needs no type: a file of a
// composition of your own loads with that type's load().
#include <r4d/data/frames.hpp>
#include <r4d/estimator.hpp>
#include <r4d/eval/evaluate.hpp>
#include <r4d/models/recipes.hpp>
#include <r4d/models/predictor.hpp>
#include <r4d/sim/dataset.hpp>
#include <r4d/train/trainer.hpp>

#include <cstdio>
#include <filesystem>
#include <type_traits>
#include <vector>

namespace fs = std::filesystem;

using Geometry = r4d::Estimator<r4d::backbone::None,                                     // no image
                                r4d::nodes<r4d::BoxEmbedding<64>>,                       // target: box and class
                                r4d::edges<r4d::SharedReference, r4d::GeoRatio<64>>,     // reference + ratio cues
                                r4d::fusion::Attention<2, 64>,                           // weights over references
                                r4d::heads<r4d::BasicAbsoluteHead<128>, r4d::BasicRelativeHead<128>>>;
static_assert(std::is_same_v<Geometry, r4d::models::GeometryR4D>);

int main(int argc, char** argv) try {
    const fs::path dir = argc > 1 ? fs::path(argv[1]) : fs::temp_directory_path() / "r4d-example-train-save-reload";

    // A small world in KITTI's object format (image_2, label_2, calib, lidar/, ...): 160 frames,
    // a quarter of them in the val split. The same seed writes the same files.
    r4d::sim::WorldSettings world;
    world.width = 320, world.height = 96, world.supersample = 1;
    r4d::sim::write_dataset(dir / "world", world, /*seed=*/3, /*frames=*/160, /*val_fraction=*/0.25);

    // Targets are the vehicles beyond LiDAR's 40 m; references are the LiDAR detections within it.
    const std::vector<r4d::Frame> train = r4d::data::load_frames(dir / "world", "train");
    const std::vector<r4d::Frame> val = r4d::data::load_frames(dir / "world", "val");

    // Train: seeded initialisation and batch order, so the run prints the same numbers each time
    // (for one thread count).
    Geometry trained({.seed = 1});
    // The world's recipe (models/recipes.hpp: batches of 8, AdamW 2e-3, cosine decay), 30 epochs,
    // no distance augmentation, half of the references dropped.
    r4d::train::TrainerOptions recipe = r4d::models::world_image_recipe(30, 0, r4d::models::world_reference_dropout);
    recipe.seed = r4d::models::trainer_seed(1);
    recipe.progress = r4d::train::TrainerOptions::Progress::never;
    const r4d::train::TrainReport report = r4d::train::Trainer<Geometry>(recipe).fit(trained, train);
    std::printf("trained %s\n  on %zu frames, %d epochs, %.1f s\n", trained.signature().c_str(), train.size(),
                recipe.epochs, report.seconds);

    // Save: weights under stable dotted names, the composition's signature, and a parity sample
    // (a small frame and its predictions) that load() checks.
    const fs::path file = dir / "geometry.safetensors";
    trained.save(file);

    // Reload into a fresh estimator (initialised with another seed, so nothing is shared).
    Geometry reloaded({.seed = 99});
    const auto loaded = reloaded.load(file);
    std::printf("saved and reloaded %s (parity sample %s)\n", file.string().c_str(),
                loaded.sample_checked ? "checked" : loaded.note.c_str());

    // The same file opened without naming its type: models::open finds the composition by the
    // signature the file records and returns a type-erased predictor (const, thread-safe predict).
    const r4d::models::Predictor opened = r4d::models::open(file.string());
    std::printf("models::open: the file holds the '%s' composition\n", std::string(opened.info().name).c_str());

    // Same predictions, bit for bit, on every val target.
    std::size_t targets = 0, differ = 0, differ_opened = 0;
    for (const r4d::Frame& f : val) {
        const auto a = trained.predict(f), b = reloaded.predict(f), c = opened.predict(f);
        for (std::size_t t = 0; t < a.size(); ++t, ++targets) {
            differ += a[t].distance != b[t].distance;
            differ_opened += a[t].distance != c[t].distance;
        }
    }
    std::printf("val: %zu targets, %zu predictions differ after load(), %zu after models::open\n", targets, differ,
                differ_opened);

    // The paper's metrics on the val split (targets at 40-250 m).
    const r4d::eval::Evaluation ev = r4d::eval::evaluate(reloaded, val);
    const r4d::eval::Metrics& m = ev.metrics;
    std::printf("val metrics: %zu targets, <5%% %.3f, <10%% %.3f, <15%% %.3f, abs_rel %.4f, rmse %.2f m\n", m.count,
                m.lt5, m.lt10, m.lt15, m.abs_rel, m.rmse);
    return differ == 0 && differ_opened == 0 && targets > 0 ? 0 : 1;
} catch (const std::exception& e) {
    std::fprintf(stderr, "train_save_reload: %s\n", e.what());
    return 1;
}
