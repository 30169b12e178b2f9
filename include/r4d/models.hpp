#pragma once
// The named compositions and their training recipes: what `r4d train --model NAME` trains, what
// `r4d-reproduce` reports in docs/results.md, and what a user composes from. One place for each,
// so the documented numbers come from the code a user calls.
//
//   geometry     geometry-only R4D: box size and class as the node, KITTI's ratio cues as the
//                pair feature, attention fusion (labels or detector boxes; no images)
//   geometry-na  the same with mean fusion (R4D-NA)
//   image        image R4D: ROI feature and box geometry as the node, union ROI and the paper's
//                geo-distance pair features, attention fusion (needs images)
//   image-na     the same with mean fusion
//   zhu          Zhu & Fang 2019: the target's ROI feature alone, no references (needs images)
//   geometry-laplace, image-laplace
//                geometry and image with an uncertainty head (LaplaceHead): the same distance,
//                and an interval for it (TargetPrediction::spread, ::interval)
//
// Every composition here has both heads (absolute or Laplace, and relative) except zhu (no
// references, no relative head). The image models share one small trunk (ResNet-18 at base width 8, stopped
// after layer2: stride 8), which trains in minutes on 2 cores at 320 x 96.
#include <array>
#include <cstdint>
#include <string_view>

#include "r4d/estimator.hpp"
#include "r4d/train/trainer.hpp"

namespace r4d::models {

inline constexpr int width = 64;  // node, ROI, union and pair embedding widths
using Heads = heads<BasicAbsoluteHead<128>, BasicRelativeHead<128>>;
using LaplaceHeads = heads<BasicLaplaceHead<128>, BasicRelativeHead<128>>;

using GeometryR4D = Estimator<backbone::None, nodes<BoxEmbedding<width>>, edges<SharedReference, GeoRatio<width>>,
                              fusion::Attention<2, width>, Heads>;
using GeometryR4DNA = Estimator<backbone::None, nodes<BoxEmbedding<width>>, edges<SharedReference, GeoRatio<width>>,
                                fusion::Mean, Heads>;
using GeometryR4DLaplace = Estimator<backbone::None, nodes<BoxEmbedding<width>>,
                                     edges<SharedReference, GeoRatio<width>>, fusion::Attention<2, width>, LaplaceHeads>;

using SmallTrunk = backbone::ResNet<18>;
inline SmallTrunk small_trunk(std::uint64_t seed, int in_channels = 3) {
    return SmallTrunk({.in_channels = in_channels, .width = 0.125, .last_stage = 2, .seed = seed});
}
// R4D's node on images: the ROI feature and the box geometry. ROIAlign resamples every box to
// 7 x 7, which takes the box's size away from the ROI feature (docs/results.md, "where the
// accuracy goes").
using ImageNode = nodes<RoiEmbedding<width>, BoxEmbedding<width>>;
using ImagePairs = edges<SharedReference, UnionEmbedding<width>, GeoDistance<width>>;
using ImageR4D = Estimator<SmallTrunk, ImageNode, ImagePairs, fusion::Attention<2, width>, Heads>;
using ImageR4DNA = Estimator<SmallTrunk, ImageNode, ImagePairs, fusion::Mean, Heads>;
using ImageR4DLaplace = Estimator<SmallTrunk, ImageNode, ImagePairs, fusion::Attention<2, width>, LaplaceHeads>;
using ZhuFang = Estimator<SmallTrunk, nodes<RoiEmbedding<width>>, edges<>, fusion::Mean, heads<BasicAbsoluteHead<128>>>;

// An estimator of a composition, its trunk (if any) seeded like its other parameters.
template <class Est>
Est make(EstimatorOptions options = {}) {
    if constexpr (std::is_same_v<std::remove_cvref_t<decltype(std::declval<Est&>().backbone())>, SmallTrunk>)
        return Est(options, small_trunk(options.seed));
    else
        return Est(options);
}

// ---- recipes ------------------------------------------------------------------------------
// The KITTI geometry recipe: what the drive-disjoint protocol (baselines/kitti_geometry.hpp)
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

// ---- the catalogue -----------------------------------------------------------------------------
struct ModelInfo {
    std::string_view name;
    std::string_view needs;        // the inputs a frame must have
    std::string_view description;
    bool images = false;           // needs image_2/
    bool references = true;        // uses references (LiDAR, radar, map)
    bool spread = false;           // has an uncertainty head (intervals; r4d train --calibration-split)
};

inline constexpr std::array<ModelInfo, 7> catalogue{{
    {"geometry", "2D boxes (labels or a detector's) and references", "geometry-only R4D: box size and class, ratio pair cues, attention", false, true},
    {"geometry-na", "2D boxes (labels or a detector's) and references", "geometry-only R4D-NA: as geometry, mean fusion", false, true},
    {"image", "images, 2D boxes and references", "image R4D: ROI feature + box geometry, union ROI + geo-distance pairs, attention", true, true},
    {"image-na", "images, 2D boxes and references", "image R4D-NA: as image, mean fusion", true, true},
    {"zhu", "images and 2D boxes", "Zhu & Fang 2019: the target's ROI feature, no references", true, false},
    {"geometry-laplace", "2D boxes (labels or a detector's) and references", "geometry with an uncertainty head: the distance and an interval", false, true, true},
    {"image-laplace", "images, 2D boxes and references", "image with an uncertainty head: the distance and an interval", true, true, true},
}};

inline const ModelInfo* find_model(std::string_view name) {
    for (const ModelInfo& m : catalogue)
        if (m.name == name) return &m;
    return nullptr;
}

// Calls f(ModelInfo, Est-typed tag) for the composition named `name`; false when none is.
template <class Fn>
bool with_model(std::string_view name, Fn&& f) {
    const auto call = [&]<class Est>(std::string_view n) {
        if (name != n) return false;
        f(*find_model(n), static_cast<Est*>(nullptr));
        return true;
    };
    return call.template operator()<GeometryR4D>("geometry") || call.template operator()<GeometryR4DNA>("geometry-na") ||
           call.template operator()<ImageR4D>("image") || call.template operator()<ImageR4DNA>("image-na") ||
           call.template operator()<ZhuFang>("zhu") ||
           call.template operator()<GeometryR4DLaplace>("geometry-laplace") ||
           call.template operator()<ImageR4DLaplace>("image-laplace");
}

// The recipe a model trains with by default: KITTI's for the geometry models, the world's for
// the image models, with the full scale's reference dropout (a user's frames can lack references).
inline train::TrainerOptions default_recipe(const ModelInfo& m) {
    if (!m.images) return kitti_geometry_recipe();
    return m.references ? world_image_recipe(14, 200, world_reference_dropout) : world_image_recipe(14, 0);
}

}  // namespace r4d::models
