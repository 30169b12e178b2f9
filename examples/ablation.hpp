#pragma once
// What the three ablation examples share (copy it with them): a small synthetic world, one recipe,
// and a table of compositions trained with seeds 1..3, each row the mean +- sd over the seeds
// (r4d::eval's summary renderer, the one r4d-reproduce prints its folds with). On a world this
// small a difference inside the seeds' spread says nothing; `r4d-reproduce sim --scale full` gives
// docs/results.md's tables on a 4000-frame world.
#include <r4d/data/frames.hpp>
#include <r4d/eval/evaluate.hpp>
#include <r4d/eval/table.hpp>
#include <r4d/models/recipes.hpp>
#include <r4d/sim/dataset.hpp>
#include <r4d/train/trainer.hpp>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

namespace ablation {

struct World {
    std::vector<r4d::Frame> train, val;
};

// 400 frames at 320 x 96, a quarter for val, written under `dir` (the same files every time):
// targets are the vehicles beyond LiDAR's 40 m, references the LiDAR detections within it.
inline World world(const std::filesystem::path& dir) {
    r4d::sim::WorldSettings settings;
    settings.width = 320, settings.height = 96, settings.supersample = 1;
    r4d::sim::write_dataset(dir / "world", settings, /*seed=*/5, /*frames=*/400, /*val_fraction=*/0.25);
    World w{r4d::data::load_frames(dir / "world", "train"), r4d::data::load_frames(dir / "world", "val")};
    std::printf("world: %zu train frames, %zu val frames\n", w.train.size(), w.val.size());
    return w;
}

// Trains the composition with seeds 1..3 (initialisation and batch order), one recipe for all,
// and summarises its three evaluations on val.
template <class Est>
r4d::eval::MetricsSummary run(const std::string& name, const World& w) {
    std::vector<r4d::eval::Metrics> per_seed;
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
        r4d::train::TrainerOptions recipe;
        recipe.epochs = 40;
        recipe.batch_frames = 8;
        recipe.lr = 2e-3;
        recipe.warmup_iters = 20;
        recipe.reference_dropout = 0.5;  // a target also learns to stand without its references
        recipe.seed = r4d::models::trainer_seed(seed);
        recipe.progress = r4d::train::TrainerOptions::Progress::never;
        Est est({.seed = seed});
        r4d::train::Trainer<Est>(recipe).fit(est, w.train);
        per_seed.push_back(r4d::eval::evaluate(est, w.val).metrics);
    }
    return r4d::eval::summarise(name, per_seed);
}

inline void print(const std::string& title, const std::vector<r4d::eval::MetricsSummary>& rows) {
    std::fputs(r4d::eval::markdown_summary(title + ": mean +- sd over 3 seeds", rows).c_str(), stdout);
}

}  // namespace ablation
