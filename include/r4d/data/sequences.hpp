#pragma once
// A KITTI tracking root read into sequences: per sequence its calibration, and per frame its
// labels with track ids, the ego pose (from the oxts) and where its image is. KITTI's tracking
// training folder and the synthetic world's drives (r4d-sim --sequences) read the same way; the
// world's LiDAR detections (lidar/<seq>.txt, associated to tracks) come along where present.
//
//   <root>/label_02/<seq>.txt   calib/<seq>.txt   oxts/<seq>.txt   image_02/<seq>/<frame>.png
//   <root>/ImageSets/<split>.txt  (sequence ids; without it, split "all" names every label_02 file)
#include "r4d/core/eigen.hpp"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/core/random.hpp"
#include "r4d/io/kitti.hpp"
#include "r4d/io/kitti_tracking.hpp"
#include "r4d/io/png.hpp"

namespace r4d::data {

namespace fs = std::filesystem;

struct TrackingFrame {
    int index = 0;
    std::vector<kitti::TrackedObject> labels;  // label_02 lines of this frame, DontCare included
    std::vector<kitti::TrackedObject> lidar;   // LiDAR detections with the track they belong to
    // This frame's camera frame to frame 0's: a point p seen now is at pose * p in frame 0's
    // camera coordinates (identity where the sequence has no oxts).
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    std::optional<fs::path> image;             // image_02/<seq>/<frame>.png, where present
};

struct Sequence {
    std::string id;
    kitti::Calibration calibration;
    int width = 0, height = 0;                 // image size: the first image's, else world.json's, else 0
    double rate = 10;                          // frames per second: world.json's, else KITTI's 10 Hz
    bool has_poses = false;                    // oxts/<seq>.txt was there
    std::vector<TrackingFrame> frames;         // frames[i].index == i
};

namespace detail {

inline std::vector<std::vector<kitti::TrackedObject>> by_frame(std::vector<kitti::TrackedObject> objects,
                                                               std::size_t frames, const fs::path& source) {
    std::vector<std::vector<kitti::TrackedObject>> out(frames);
    for (auto& t : objects) {
        require(std::size_t(t.frame) < frames, source.string(), "frame ", t.frame, " is beyond the sequence's ",
                frames, " frames (oxts/ has one line per frame)");
        out[std::size_t(t.frame)].push_back(std::move(t));
    }
    return out;
}

}  // namespace detail

// Reads sequence `id` of a tracking root.
inline Sequence read_sequence(const fs::path& root, std::string_view id) {
    require(kitti::valid_id(id), root.string(), "bad sequence id '", id, "'");
    Sequence s;
    s.id = std::string(id);
    const std::string txt = s.id + ".txt";
    s.calibration = kitti::read_calib(root / "calib" / txt);
    auto labels = kitti::read_tracking_labels(root / "label_02" / txt);
    const fs::path oxts_path = root / "oxts" / txt, lidar_path = root / "lidar" / txt;
    std::vector<Eigen::Isometry3d> poses;
    if (fs::exists(oxts_path)) {
        poses = kitti::camera_poses(kitti::read_oxts(oxts_path), s.calibration);
        s.has_poses = true;
    }
    int frames = int(poses.size());
    if (!s.has_poses)
        for (const auto& t : labels) frames = std::max(frames, t.frame + 1);
    auto labels_by_frame = detail::by_frame(std::move(labels), std::size_t(frames), root / "label_02" / txt);
    auto lidar_by_frame = std::vector<std::vector<kitti::TrackedObject>>(std::size_t(frames));
    if (fs::exists(lidar_path))
        lidar_by_frame = detail::by_frame(kitti::parse_tracking_labels(io::read_file(lidar_path, "LiDAR detection file"),
                                                                       lidar_path.string(), kitti::object_classes, true),
                                          std::size_t(frames), lidar_path);
    s.frames.resize(std::size_t(frames));
    for (int i = 0; i < frames; ++i) {
        TrackingFrame& f = s.frames[std::size_t(i)];
        f.index = i;
        f.labels = std::move(labels_by_frame[std::size_t(i)]);
        f.lidar = std::move(lidar_by_frame[std::size_t(i)]);
        if (s.has_poses) f.pose = poses[std::size_t(i)];
        char name[16];
        std::snprintf(name, sizeof name, "%06d.png", i);
        const fs::path image = root / "image_02" / s.id / name;
        if (fs::exists(image)) f.image = image;
    }
    for (const auto& f : s.frames)
        if (f.image) {
            const io::ImageSize size = io::png_size(*f.image);
            s.width = int(size.width), s.height = int(size.height);
            break;
        }
    if (fs::is_regular_file(root / "world.json")) {
        const nlohmann::json world = nlohmann::json::parse(io::read_file(root / "world.json", "world description"), nullptr, false);
        if (world.is_object() && world.contains("settings") && s.width == 0)
            s.width = world["settings"].value("width", 0), s.height = world["settings"].value("height", 0);
        if (world.is_object() && world.contains("sequences")) s.rate = world["sequences"].value("rate_hz", 10.0);
        require(std::isfinite(s.rate) && s.rate > 0, (root / "world.json").string(), "bad frame rate ", s.rate);
    }
    return s;
}

// Whether `root` is a tracking root (label_02/) rather than an object-format one (label_2/).
inline bool is_tracking_root(const fs::path& root) {
    std::error_code error;
    return fs::is_directory(root / "label_02", error);
}

// The sequence ids of a split: ImageSets/<split>.txt, or (split "all") every label_02/*.txt.
inline std::vector<std::string> sequence_ids(const fs::path& root, std::string_view split) {
    const fs::path list = root / "ImageSets" / (std::string(split) + ".txt");
    if (fs::exists(list) || split != "all") return kitti::read_image_set(list);
    std::vector<std::string> ids;
    std::error_code error;
    for (const auto& entry : fs::directory_iterator(root / "label_02", error))
        if (entry.path().extension() == ".txt") ids.push_back(entry.path().stem().string());
    require(!error, (root / "label_02").string(), "cannot list the tracking labels: ", error.message());
    std::sort(ids.begin(), ids.end());
    return ids;
}

inline std::vector<Sequence> read_sequences(const fs::path& root, std::string_view split) {
    std::vector<Sequence> out;
    for (const std::string& id : sequence_ids(root, split)) out.push_back(read_sequence(root, id));
    return out;
}

// What a real tracker does to perfect tracks, for benches that are not run on perfect ones only.
//   id_switch  share of tracks that, at one frame of their life, swap identities with the track
//              nearest in the image (both keep the other's id from then on)
//   fragment   share of tracks that are lost once and come back under a new id
//   missed     share of label lines dropped (frames the detector missed the object)
// The LiDAR detections follow the ids their tracks end up with. Seeded: one seed, one result.
struct TrackerImperfections {
    double id_switch = 0, fragment = 0, missed = 0;
    std::uint64_t seed = 0;

    void validate() const {
        for (double p : {id_switch, fragment, missed})
            require(std::isfinite(p) && p >= 0 && p <= 1, "data::TrackerImperfections",
                    "shares must lie in [0, 1], got ", p);
    }
    bool none() const { return id_switch == 0 && fragment == 0 && missed == 0; }
};

inline Sequence with_imperfections(Sequence s, const TrackerImperfections& options) {
    options.validate();
    if (options.none()) return s;
    Rng rng(options.seed ^ std::hash<std::string>{}(s.id));
    // Each track's frames, in order.
    std::map<int, std::vector<int>> life;
    for (const auto& f : s.frames)
        for (const auto& t : f.labels)
            if (t.track_id >= 0) life[t.track_id].push_back(f.index);
    int next_id = life.empty() ? 0 : life.rbegin()->first + 1;
    // rename[frame][old id] = new id, built as events: from frame `at` on, `from` reads `to`.
    struct Event { int at, a, b; bool swap; };
    std::vector<Event> events;
    for (const auto& entry : life) {
        const int id = entry.first;  // not a structured binding: the lambda below captures it
        const std::vector<int>& frames = entry.second;
        if (frames.size() < 2) continue;
        const int at = frames[1 + rng.below(frames.size() - 1)];
        if (rng.bernoulli(options.fragment)) events.push_back({at, id, next_id++, false});
        if (rng.bernoulli(options.id_switch)) {
            // The other track: the one whose box centre is nearest at that frame.
            const auto& labels = s.frames[std::size_t(at)].labels;
            const auto me = std::find_if(labels.begin(), labels.end(), [&](const auto& t) { return t.track_id == id; });
            double best = 1e300;
            int other = -1;
            for (const auto& t : labels) {
                if (t.track_id < 0 || t.track_id == id) continue;
                const double dx = t.object.box.center_x() - me->object.box.center_x();
                const double dy = t.object.box.center_y() - me->object.box.center_y();
                if (dx * dx + dy * dy < best) best = dx * dx + dy * dy, other = t.track_id;
            }
            if (other >= 0) events.push_back({at, id, other, true});
        }
    }
    std::sort(events.begin(), events.end(), [](const Event& x, const Event& y) { return x.at < y.at; });
    // Replay the events in time: `current` maps a true track to the id it carries now.
    std::map<int, int> current;
    const auto id_of = [&](int track) {
        const auto it = current.find(track);
        return it == current.end() ? track : it->second;
    };
    std::size_t e = 0;
    for (auto& f : s.frames) {
        for (; e < events.size() && events[e].at <= f.index; ++e) {
            const Event& ev = events[e];
            if (ev.swap) {
                const int ia = id_of(ev.a), ib = id_of(ev.b);
                current[ev.a] = ib, current[ev.b] = ia;
            } else {
                current[ev.a] = ev.b;
            }
        }
        for (auto* objects : {&f.labels, &f.lidar})
            for (auto& t : *objects)
                if (t.track_id >= 0) t.track_id = id_of(t.track_id);
        if (options.missed > 0)
            std::erase_if(f.labels, [&](const kitti::TrackedObject& t) { return !t.object.is_dont_care() && rng.bernoulli(options.missed); });
    }
    return s;
}

}  // namespace r4d::data
