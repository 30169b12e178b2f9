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

#include <algorithm>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/io/kitti.hpp"
#include "r4d/io/kitti_tracking.hpp"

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
    return s;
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

}  // namespace r4d::data
