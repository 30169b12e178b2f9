// detector_targets: a detector's boxes as the targets of a trained geometry model, read from a
// KITTI-format detections folder (what `r4d predict --targets DIR` reads), matched to the frame's
// references and labels, and predicted; prints each target with the references it used.
//
//   detector_targets [DIR]     DIR: where the world, the detections and the model go (default:
//                              a folder under the system's temporary directory)
//
// The detector is simulated: every labelled vehicle of a val frame, its box moved as a detector
// would (each edge by a normal offset of 5 % of the box's side, r4d::jitter_box), with a score,
// one in ten missed, written in KITTI's object results format (label_2 plus a score). With a real
// detector, point `detections` at its output folder instead.
#include <r4d/data/detections.hpp>
#include <r4d/data/frames.hpp>
#include <r4d/eval/evaluate.hpp>
#include <r4d/models/recipes.hpp>
#include <r4d/sim/dataset.hpp>
#include <r4d/train/trainer.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <numeric>
#include <vector>

namespace fs = std::filesystem;

int main(int argc, char** argv) try {
    const fs::path dir = argc > 1 ? fs::path(argv[1]) : fs::temp_directory_path() / "r4d-example-detector-targets";
    const fs::path world = dir / "world", detections = dir / "detections";

    // A small world in KITTI's object format; targets are the vehicles beyond LiDAR's 40 m.
    r4d::sim::WorldSettings settings;
    settings.width = 320, settings.height = 96, settings.supersample = 1;
    r4d::sim::write_dataset(world, settings, /*seed=*/11, /*frames=*/240, /*val_fraction=*/0.25);
    const std::vector<r4d::Frame> train = r4d::data::load_frames(world, "train");
    const std::vector<r4d::Frame> val = r4d::data::load_frames(world, "val");

    // The geometry model (box size and class, ratio pairs, attention), trained on label boxes
    // with box jitter, so that it has seen boxes as loose as a detector's.
    // The world's recipe (models/recipes.hpp: batches of 8, AdamW 2e-3, cosine decay), 40 epochs,
    // no distance augmentation, half of the references dropped.
    r4d::train::TrainerOptions recipe = r4d::models::world_image_recipe(40, 0, r4d::models::world_reference_dropout);
    recipe.box_jitter = 0.05;
    recipe.progress = r4d::train::TrainerOptions::Progress::never;
    r4d::models::GeometryR4D model({.seed = 1});
    r4d::train::Trainer<r4d::models::GeometryR4D>(recipe).fit(model, train);

    // The "detector": one detections file per val frame, <detections>/<id>.txt.
    fs::create_directories(detections);
    r4d::Rng rng(2024);
    for (const r4d::Frame& f : val) {
        std::vector<r4d::Object3D> found;
        for (r4d::Object3D o : r4d::kitti::read_labels(world / "label_2" / (f.id + ".txt"))) {
            if (o.is_dont_care() || rng.bernoulli(0.1)) continue;  // a miss
            o.box = r4d::jitter_box(o.box, 0.05, f.width, f.height, rng);
            o.score = rng.uniform(0.5, 1.0);
            found.push_back(o);
        }
        r4d::kitti::write_labels(detections / (f.id + ".txt"), found);
    }

    // The detector's boxes as targets: a box a LiDAR reference already covers is not a target;
    // a target's ground truth is the label target it overlaps (IoU >= 0.5), when one does.
    std::vector<r4d::Frame> detected;
    std::size_t boxes = 0, without_truth = 0;
    for (const r4d::Frame& f : val) {
        const std::vector<r4d::Object3D> found = r4d::kitti::read_detections(detections / (f.id + ".txt"));
        r4d::Frame d = f;
        d.targets = r4d::data::match_detections(f, found).targets;
        boxes += d.targets.size();
        without_truth += std::erase_if(d.targets, [](const r4d::Target& t) { return !t.distance; });
        detected.push_back(std::move(d));
    }
    std::printf("val: %zu frames, %zu detector targets (%zu without a matching label, left out of the metrics)\n",
                val.size(), boxes, without_truth);

    // One frame in full: each target, its distance, and the references the model weighed most.
    for (const r4d::Frame& f : detected) {
        if (f.targets.size() < 2 || f.references.size() < 2) continue;
        std::printf("\nframe %s: %zu targets, %zu references\n", f.id.c_str(), f.targets.size(), f.references.size());
        const std::vector<r4d::TargetPrediction> out = model.predict(f);
        for (std::size_t t = 0; t < out.size(); ++t) {
            const r4d::Target& target = f.targets[t];
            std::printf("  %s box (%.1f, %.1f, %.1f, %.1f): %.1f m (truth %.1f m), from %zu references:\n",
                        target.type.c_str(), target.box.x1(), target.box.y1(), target.box.x2(), target.box.y2(),
                        out[t].distance, *target.distance, out[t].references.size());
            // The pairs in order of their fusion weight, the three heaviest shown.
            std::vector<std::size_t> order(out[t].references.size());
            std::iota(order.begin(), order.end(), std::size_t{0});
            std::sort(order.begin(), order.end(), [&](auto a, auto b) { return out[t].weights[a] > out[t].weights[b]; });
            for (std::size_t k = 0; k < order.size() && k < 3; ++k) {
                const int index = out[t].references[order[k]];
                const r4d::Reference& r = f.references[index];
                std::printf("    reference %d (%s, %.1f m): weight %.3f\n", index, r.type.c_str(), r.distance,
                            out[t].weights[order[k]]);
            }
        }
        break;
    }

    // The same model on label boxes and on the detector's boxes.
    const auto line = [](const char* name, const r4d::eval::Metrics& m) {
        std::printf("%-18s %7zu %7.3f %7.3f %9.4f %8.2f\n", name, m.count, m.lt5, m.lt10, m.abs_rel, m.rmse);
    };
    std::printf("\n%-18s %7s %7s %7s %9s %8s\n", "targets", "count", "<5%", "<10%", "abs_rel", "rmse m");
    line("label boxes", r4d::eval::evaluate(model, val).metrics);
    line("detector boxes", r4d::eval::evaluate(model, detected).metrics);
    return 0;
} catch (const std::exception& e) {
    std::fprintf(stderr, "detector_targets: %s\n", e.what());
    return 1;
}
