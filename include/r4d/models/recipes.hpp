#pragma once
// The training recipes of the named compositions (models.hpp): what `r4d train` trains with, what
// the KITTI protocol and `r4d-reproduce` use. Apart from models.hpp so that a translation unit
// that only predicts does not compile the trainer.
#include "r4d/models.hpp"
#include "r4d/train/trainer.hpp"

namespace r4d::models {

// The trainer's seed (batch order, augmentation and dropout draws) of a model whose parameters
// are initialised from `model_seed`: every documented run used this rule (model seed 1: 7).
inline std::uint64_t trainer_seed(std::uint64_t model_seed) { return 6 + model_seed; }

// ---- recipes ------------------------------------------------------------------------------
// The KITTI geometry recipe: what the drive-disjoint protocol (experiments/kitti_protocol.hpp)
// trains geometry-only R4D with. 100 epochs of batches of 8 frames, AdamW at 1e-3 with 100
// warm-up iterations and cosine decay, half of each batch's references dropped (without it the
// reference path memorised drives). Distance augmentation: the protocol chooses sigma 0 or the
// paper's KITTI 50 m per fold on an inner validation fold; 0 won 3 of the 5 folds
// (docs/results.md), so it is this recipe's default.
inline train::TrainerOptions kitti_geometry_recipe(double sigma = 0) {
    train::TrainerOptions t;
    t.epochs = 100;
    t.batch_frames = 8;
    t.lr = 1e-3;
    t.warmup_iters = 100;
    if (sigma > 0) t.augmentation = train::Augmentation{sigma, false};
    t.reference_dropout = 0.5;
    return t;
}

// The reference dropout of the world's full scale and of `r4d train`'s image models, chosen on a
// development world (docs/results.md): a frame without references is then answered from its boxes.
inline constexpr double world_reference_dropout = 0.5;

// The synthetic world's image recipe (docs/results.md's tables): batches of 8 frames, AdamW at
// 2e-3, 40 warm-up iterations, cosine decay over `epochs` (14 at the standard scale, 20 at the
// full one), the paper's distance augmentation (sigma 200 m) for models with references.
// `reference_dropout` drops each reference of a training batch with that probability, so the
// model also sees frames with few or no references (the full scale: world_reference_dropout).
inline train::TrainerOptions world_image_recipe(int epochs = 14, double sigma = 200, double reference_dropout = 0) {
    train::TrainerOptions t;
    t.epochs = epochs;
    t.batch_frames = 8;
    t.lr = 2e-3;
    t.warmup_iters = 40;
    if (sigma > 0) t.augmentation = train::Augmentation{sigma};
    t.reference_dropout = reference_dropout;
    return t;
}

// The recipe a model trains with by default: KITTI's for the geometry models, the world's for
// the image models, with the full scale's reference dropout (a user's frames can lack references).
inline train::TrainerOptions default_recipe(const ModelInfo& m) {
    if (!m.images) return kitti_geometry_recipe();
    return m.references ? world_image_recipe(14, 200, world_reference_dropout) : world_image_recipe(14, 0);
}

}  // namespace r4d::models
