#pragma once
// The named compositions (their training recipes: models/recipes.hpp): what `r4d train --model NAME` trains, what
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
//   geometry-temporal
//                geometry with a track's own past as references (references::TrackHistory: its
//                LiDAR measurements and the model's own earlier estimates) and the temporal pair
//                features; reads tracking roots, streamed (r4d::Stream)
//   geometry-temporal-laplace
//                geometry-temporal with the uncertainty head: intervals, and its own estimates
//                carry their spread into the next frames (PastObservation::spread)
//
// Every composition here has both heads (absolute or Laplace, and relative) except zhu (no
// references, no relative head). The image models share one small trunk (ResNet-18 at base width 8, stopped
// after layer2: stride 8), which trains in minutes on 2 cores at 320 x 96.
#include <array>
#include <cstdint>
#include <memory>
#include <string_view>
#include <type_traits>

#include "r4d/estimator.hpp"

namespace r4d::models {

inline constexpr int width = 64;  // node, ROI, union and pair embedding widths
using Heads = heads<BasicAbsoluteHead<128>, BasicRelativeHead<128>>;
using LaplaceHeads = heads<BasicLaplaceHead<128>, BasicRelativeHead<128>>;

using Attention = fusion::Attention<2, width>;
using GeometryNode = nodes<BoxEmbedding<width>>;
using GeometryPairs = edges<SharedReference, GeoRatio<width>>;
using GeometryR4D = Estimator<backbone::None, GeometryNode, GeometryPairs, Attention, Heads>;
using GeometryR4DNA = Estimator<backbone::None, GeometryNode, GeometryPairs, fusion::Mean, Heads>;
using GeometryR4DLaplace = Estimator<backbone::None, GeometryNode, GeometryPairs, Attention, LaplaceHeads>;
// Geometry R4D with a track's own past as references (references::TrackHistory): the pairs add
// the temporal features.
using GeometryTemporalPairs = edges<SharedReference, GeoRatio<width>, TemporalFeatures<32>>;
using GeometryTemporalR4D = Estimator<backbone::None, GeometryNode, GeometryTemporalPairs, Attention, Heads>;
using GeometryTemporalR4DLaplace = Estimator<backbone::None, GeometryNode, GeometryTemporalPairs, Attention, LaplaceHeads>;

using SmallTrunk = backbone::ResNet<18>;
// A template only so that a unit which never calls it does not compile the trunk's code.
template <class Trunk = SmallTrunk>
Trunk small_trunk(std::uint64_t seed, int in_channels = 3) {
    return Trunk({.in_channels = in_channels, .width = 0.125, .last_stage = 2, .seed = seed});
}
// R4D's node on images: the ROI feature and the box geometry. ROIAlign resamples every box to
// 7 x 7, which takes the box's size away from the ROI feature (docs/results.md, "where the
// accuracy goes").
using ImageNode = nodes<RoiEmbedding<width>, BoxEmbedding<width>>;
using ImagePairs = edges<SharedReference, UnionEmbedding<width>, GeoDistance<width>>;
using ZhuNode = nodes<RoiEmbedding<width>>;
using ZhuHeads = heads<BasicAbsoluteHead<128>>;
using ImageR4D = Estimator<SmallTrunk, ImageNode, ImagePairs, Attention, Heads>;
using ImageR4DNA = Estimator<SmallTrunk, ImageNode, ImagePairs, fusion::Mean, Heads>;
using ImageR4DLaplace = Estimator<SmallTrunk, ImageNode, ImagePairs, Attention, LaplaceHeads>;
using ZhuFang = Estimator<SmallTrunk, ZhuNode, edges<>, fusion::Mean, ZhuHeads>;

// An estimator of a composition, its trunk (if any) seeded like its other parameters and reading
// `in_channels` image channels (4: RGB and a sparse LiDAR depth channel). make_unique: the same on
// the heap (an Estimator is not movable).
template <class Est, class Construct>
decltype(auto) construct(Construct&& construct, EstimatorOptions options, int in_channels) {
    if constexpr (std::is_same_v<std::remove_cvref_t<decltype(std::declval<Est&>().backbone())>, SmallTrunk>)
        return construct(options, small_trunk(options.seed, in_channels));
    else
        return construct(options);
}
template <class Est>
Est make(EstimatorOptions options = {}, int in_channels = 3) {
    return construct<Est>([](auto&&... args) { return Est(args...); }, options, in_channels);
}
template <class Est>
std::unique_ptr<Est> make_unique(EstimatorOptions options = {}, int in_channels = 3) {
    return construct<Est>([](auto&&... args) { return std::make_unique<Est>(args...); }, options, in_channels);
}

// ---- the catalogue -----------------------------------------------------------------------------
struct ModelInfo {
    std::string_view name;
    std::string_view needs;        // the inputs a frame must have
    std::string_view description;
    bool images = false;           // needs image_2/
    bool references = true;        // uses references (LiDAR, radar, map)
    bool spread = false;           // has an uncertainty head (intervals; r4d train --calibration-split)
    bool temporal = false;         // takes a track's past as references (needs a tracking root)
};

inline constexpr std::array<ModelInfo, 9> catalogue{{
    {"geometry", "2D boxes (labels or a detector's) and references", "geometry-only R4D: box size and class, ratio pair cues, attention", false, true},
    {"geometry-na", "2D boxes (labels or a detector's) and references", "geometry-only R4D-NA: as geometry, mean fusion", false, true},
    {"image", "images, 2D boxes and references", "image R4D: ROI feature + box geometry, union ROI + geo-distance pairs, attention", true, true},
    {"image-na", "images, 2D boxes and references", "image R4D-NA: as image, mean fusion", true, true},
    {"zhu", "images and 2D boxes", "Zhu & Fang 2019: the target's ROI feature, no references", true, false},
    {"geometry-laplace", "2D boxes (labels or a detector's) and references", "geometry with an uncertainty head: the distance and an interval", false, true, true},
    {"image-laplace", "images, 2D boxes and references", "image with an uncertainty head: the distance and an interval", true, true, true},
    {"geometry-temporal", "a tracking root: 2D boxes with track ids, references, ego poses",
     "geometry with the track's own past (LiDAR measurements, own estimates) as references, streamed", false, true, false, true},
    {"geometry-temporal-laplace", "a tracking root: 2D boxes with track ids, references, ego poses",
     "geometry-temporal with an uncertainty head: the distance and an interval", false, true, true, true},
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
           call.template operator()<ImageR4DLaplace>("image-laplace") ||
           call.template operator()<GeometryTemporalR4D>("geometry-temporal") ||
           call.template operator()<GeometryTemporalR4DLaplace>("geometry-temporal-laplace");
}

}  // namespace r4d::models

// ---- compiled once ---------------------------------------------------------------------------
// Each unit that uses a composition compiles its members again (about 40 % of such a unit's time;
// docs/estimator.md, "Compile time"). A program of several units can compile them once: define
// R4D_EXTERN_MODELS in every unit (each then only declares them) and include
// r4d/models/instantiate.hpp in one. The lists name each composition's parts
// (an explicit instantiation cannot name an alias); the static_asserts keep them equal to the
// aliases above.
#define R4D_GEOMETRY_MODELS(X)                                                                    \
    X(GeometryR4D, backbone::None, models::GeometryNode, models::GeometryPairs, models::Attention,  \
      models::Heads)                                                                               \
    X(GeometryR4DNA, backbone::None, models::GeometryNode, models::GeometryPairs, fusion::Mean,     \
      models::Heads)                                                                               \
    X(GeometryR4DLaplace, backbone::None, models::GeometryNode, models::GeometryPairs,              \
      models::Attention, models::LaplaceHeads)                                                     \
    X(GeometryTemporalR4D, backbone::None, models::GeometryNode, models::GeometryTemporalPairs,     \
      models::Attention, models::Heads)                                                            \
    X(GeometryTemporalR4DLaplace, backbone::None, models::GeometryNode, models::GeometryTemporalPairs, \
      models::Attention, models::LaplaceHeads)
#define R4D_IMAGE_MODELS(X)                                                                       \
    X(ImageR4D, models::SmallTrunk, models::ImageNode, models::ImagePairs, models::Attention,       \
      models::Heads)                                                                               \
    X(ImageR4DNA, models::SmallTrunk, models::ImageNode, models::ImagePairs, fusion::Mean,          \
      models::Heads)                                                                               \
    X(ImageR4DLaplace, models::SmallTrunk, models::ImageNode, models::ImagePairs, models::Attention, \
      models::LaplaceHeads)                                                                        \
    X(ZhuFang, models::SmallTrunk, models::ZhuNode, edges<>, fusion::Mean, models::ZhuHeads)
#define R4D_MODELS_SAME(name, ...) static_assert(std::is_same_v<models::name, Estimator<__VA_ARGS__>>);
#define R4D_MODELS_DECLARE(name, ...) extern template class Estimator<__VA_ARGS__>;
#define R4D_MODELS_DEFINE(name, ...) template class Estimator<__VA_ARGS__>;
namespace r4d {
R4D_GEOMETRY_MODELS(R4D_MODELS_SAME)
R4D_IMAGE_MODELS(R4D_MODELS_SAME)
#ifdef R4D_EXTERN_MODELS
R4D_GEOMETRY_MODELS(R4D_MODELS_DECLARE)
R4D_IMAGE_MODELS(R4D_MODELS_DECLARE)
#endif
}  // namespace r4d
