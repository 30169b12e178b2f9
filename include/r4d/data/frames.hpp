#pragma once
// load_frames: a KITTI-format root (real KITTI, or the synthetic world r4d-sim writes) as the
// Frames an estimator consumes.
//
// Targets follow the pseudo long-range rule (data/pseudo_long_range.hpp): label objects of the
// target classes at z >= cutoff, with their distance. References come from the library's sources
// the options ask for, reading each frame's SceneRecord (its detections: the labels, or the
// synthetic world's lidar/<id>.txt; radar and map sidecars when the options ask for them), in
// this order (OptionSources), and then from the user's ReferenceSource when one is given
// (load_frames(root, split, source, options)): a source adds to the library's, it replaces none
// (to leave LiDAR out, set FrameOptions::lidar to nullopt). The source reads the same
// SceneRecord, with whatever FrameOptions::read_scene adds to it:
//   LiDAR  LidarSource over the labels (real KITTI: no lidar/ folder) or over the synthetic
//          world's lidar/<id>.txt detections; on KITTI with the defaults this reproduces
//          build_pseudo_long_range exactly;
//   radar  RadarSource over radar/<id>.txt (synthetic roots);
//   map    MapSource over map/<id>.txt (synthetic roots).
// Frame size: the image's (its PNG header when the pixels are not loaded), else world.json's
// (synthetic roots), else FrameOptions::width x height (KITTI's usual 1242 x 375). Every frame returned passes graph::validate.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "r4d/core/frame.hpp"
#include "r4d/core/random.hpp"
#include "r4d/data/pseudo_long_range.hpp"
#include "r4d/graph/graph.hpp"
#include "r4d/io/kitti.hpp"
#include "r4d/references/references.hpp"
#include "r4d/sim/sidecars.hpp"
#include "r4d/sim/world_json.hpp"

namespace r4d::data {

namespace fs = std::filesystem;

// Where the LiDAR source reads its 3D objects.
enum class LidarInput {
    automatic,   // the lidar/ sidecar when the root has one, else the labels
    labels,      // label_2 (KITTI's pseudo long-range setting)
    detections,  // lidar/<id>.txt (the synthetic world's detections, with scores)
};

// What is known of a frame before it is read: what FrameOptions::select decides on.
struct FrameInfo {
    std::string id;
    // The lighting domain, when the root records it: a synthetic world generated with one
    // lighting. r4d-sim writes no per-frame lighting, so a "mixed" world leaves this empty.
    std::optional<sim::Lighting> lighting;
};

struct FrameOptions {
    PseudoLongRangeRule rule{};                    // targets
    std::optional<LidarOptions> lidar = LidarOptions{};  // nullopt: no LiDAR references
    LidarInput lidar_input = LidarInput::automatic;
    std::optional<RadarOptions> radar;             // set: radar references (needs radar/)
    std::optional<MapOptions> map;                 // set: map references (needs map/)
    bool load_images = false;                      // image_2/<id>.png -> Frame::image
    bool load_depth = false;                       // depth/<id>.png -> Frame::depth, metres
    // The size of a frame without an image file or world.json (KITTI's usual size).
    int width = int(kitti::default_image_size.width), height = int(kitti::default_image_size.height);
    bool keep_frames_without_targets = false;      // the pseudo long-range rule drops them
    std::uint64_t seed = 1;                        // noise and dropout of the sources
    std::function<bool(const FrameInfo&)> select;  // frames to load; empty: all of the split
    // Adds to each frame's SceneRecord before the source reads it (a custom source's own data,
    // e.g. scene.extra["v2v"] read from a sidecar of the root); empty: nothing.
    std::function<void(const fs::path& root, SceneRecord& scene)> read_scene;

    // The rule's cutoff for targets and for LiDAR's range together (40 m or 80 m in the paper).
    FrameOptions& cutoff(double metres) {
        rule.cutoff = metres;
        if (lidar) lidar->range = metres;
        return *this;
    }
};

// A FrameOptions::select that keeps frames of one lighting domain. A frame whose root records no
// lighting is an error, not silently dropped.
inline std::function<bool(const FrameInfo&)> lighting_is(sim::Lighting wanted) {
    return [wanted](const FrameInfo& f) {
        require(f.lighting.has_value(), "frame '" + f.id + "'",
                "no lighting record: only a synthetic world generated with one lighting (not 'mixed') has one");
        return *f.lighting == wanted;
    };
}

// The library's sources that FrameOptions asks for, as one ReferenceSource: LiDAR, radar and map,
// in this order, each when set.
class OptionSources {
public:
    explicit OptionSources(const FrameOptions& options) {
        if (options.lidar) lidar_.emplace(*options.lidar);
        if (options.radar) radar_.emplace(*options.radar);
        if (options.map) map_.emplace(*options.map);
    }
    std::vector<Reference> references(const SceneRecord& scene, Rng& rng) const {
        std::vector<Reference> out;
        const auto add = [&](const auto& source) {
            for (Reference& r : collect_references(source, scene, rng)) out.push_back(std::move(r));
        };
        if (lidar_) add(*lidar_);
        if (radar_) add(*radar_);
        if (map_) add(*map_);
        return out;
    }

private:
    std::optional<LidarSource> lidar_;
    std::optional<RadarSource> radar_;
    std::optional<MapSource> map_;
};

namespace detail {

// A per-frame seed from the frame's id (FNV-1a), so a frame's references do not depend on which
// other frames are loaded, or in what order.
inline std::uint64_t frame_seed(std::uint64_t seed, std::string_view id) {
    std::uint64_t h = 0xcbf29ce484222325ULL;
    for (char c : id) h = (h ^ static_cast<unsigned char>(c)) * 0x100000001b3ULL;
    return seed ^ h;
}

inline fs::path sidecar(const fs::path& root, std::string_view folder, std::string_view id, std::string_view ext) {
    const fs::path dir = root / folder;
    require(fs::is_directory(dir), dir.string(), "the root has no ", folder,
            "/ sidecar folder (only the synthetic world written by r4d-sim has one)");
    return dir / (std::string(id) + std::string(ext));
}

inline Image depth_image(const sim::DepthMap& d) {
    Image im = Image::from_shape({std::size_t(d.height), std::size_t(d.width), std::size_t(1)});
    for (std::size_t i = 0; i < d.values.size(); ++i) im.data()[i] = float(d.values[i] / 256.0);
    return im;
}

}  // namespace detail

// The frames with the library's sources the options ask for, then `source`'s references.
template <ReferenceSource Source>
std::vector<Frame> load_frames(const fs::path& root, std::string_view split, const Source& source,
                               const FrameOptions& options = {}) {
    options.rule.validate();
    if (options.lidar) options.lidar->validate();
    if (options.radar) options.radar->validate();
    if (options.map) options.map->validate();
    require(options.width > 0 && options.height > 0, "data::load_frames", "frame size must be positive, got ",
            options.width, " x ", options.height);

    require(fs::is_regular_file(root / "world.json") || !fs::exists(root / ".r4d-sim.lock"), root.string(),
            "an incomplete synthetic world (no world.json: its writer was stopped or is still running); write it again");
    const kitti::Dataset dataset(root, split);
    std::optional<sim::WorldInfo> world;
    if (fs::is_regular_file(root / "world.json")) world = sim::read_world_json(root);
    std::optional<sim::Lighting> lighting;
    if (world && world->settings.lighting != sim::Lighting::mixed) lighting = world->settings.lighting;
    const int width = world ? world->settings.width : options.width;
    const int height = world ? world->settings.height : options.height;
    // Without a LiDAR source, automatic takes the labels already read rather than a sidecar no one uses.
    const bool lidar_from_labels =
        options.lidar_input == LidarInput::labels ||
        (options.lidar_input == LidarInput::automatic && (!options.lidar || !fs::is_directory(root / "lidar")));

    const OptionSources library(options);
    std::vector<Frame> frames;
    for (std::size_t i = 0; i < dataset.size(); ++i) {
        const std::string& id = dataset.ids()[i];
        if (options.select && !options.select(FrameInfo{id, lighting})) continue;
        kitti::FrameRecord record = dataset.frame(i);

        Frame frame;
        frame.id = id;
        frame.camera = record.calib.p2;
        frame.width = width, frame.height = height;
        for (const Object3D& o : record.labels)
            if (options.rule.is_target(o)) frame.targets.push_back(Target{o.box, o.type, o.distance()});
        if (frame.targets.empty() && !options.keep_frames_without_targets) continue;

        if (options.load_images) {
            frame.image = record.load_image();
            frame.height = static_cast<int>(frame.image->shape()[0]);
            frame.width = static_cast<int>(frame.image->shape()[1]);
        } else if (!world && record.has_image()) {
            const io::ImageSize size = record.image_size();
            frame.width = static_cast<int>(size.width), frame.height = static_cast<int>(size.height);
        }
        if (options.load_depth)
            frame.depth = detail::depth_image(sim::read_depth_png(detail::sidecar(root, "depth", id, ".png")));

        SceneRecord scene;
        scene.id = id;
        scene.camera = frame.camera;
        scene.width = frame.width, scene.height = frame.height;
        scene.detections = lidar_from_labels ? std::move(record.labels)
                                             : kitti::read_labels(detail::sidecar(root, "lidar", id, ".txt"));
        if (options.radar)
            for (const sim::RadarReturn& r : sim::read_radar(detail::sidecar(root, "radar", id, ".txt")))
                scene.radar.push_back({r.range, r.azimuth, r.range_sigma, r.azimuth_sigma, r.rcs, r.box});
        if (options.map) scene.landmarks = kitti::read_labels(detail::sidecar(root, "map", id, ".txt"), kitti::any_class);
        if (options.read_scene) options.read_scene(root, scene);

        Rng rng(detail::frame_seed(options.seed, id));
        frame.references = library.references(scene, rng);
        for (Reference& r : collect_references(source, scene, rng)) frame.references.push_back(std::move(r));

        graph::validate(frame);
        frames.push_back(std::move(frame));
    }
    return frames;
}

namespace detail {
struct NoSource {  // load_frames without a user's source
    std::vector<Reference> references(const SceneRecord&, Rng&) const { return {}; }
};
}  // namespace detail

// The frames with the library's sources the options ask for (OptionSources).
inline std::vector<Frame> load_frames(const fs::path& root, std::string_view split, const FrameOptions& options = {}) {
    return load_frames(root, split, detail::NoSource{}, options);
}

}  // namespace r4d::data
