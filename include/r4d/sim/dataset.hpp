#pragma once
// Writes the synthetic world as a KITTI object-format root (image_2, label_2, calib, ImageSets)
// with its sidecars (lidar, radar, map, depth) and world.json; or its drives as a KITTI
// tracking-format root (write_sequences). The same settings and seed give byte-identical files.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/core/random.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/io/atomic_file.hpp"
#include "r4d/io/file.hpp"
#include "r4d/io/file_lock.hpp"
#include "r4d/io/kitti.hpp"
#include "r4d/io/kitti_tracking.hpp"
#include "r4d/io/png.hpp"
#include "r4d/sim/frame.hpp"
#include "r4d/sim/sequence.hpp"
#include "r4d/sim/sidecars.hpp"
#include "r4d/sim/world.hpp"
#include "r4d/sim/world_json.hpp"

namespace r4d::sim {

namespace fs = std::filesystem;

inline Image to_image(const SimFrame& f) {
    Image im = Image::from_shape({std::size_t(f.height), std::size_t(f.width), std::size_t(3)});
    std::transform(f.rgb.begin(), f.rgb.end(), im.data(), [](std::uint8_t v) { return float(v) / 255.0f; });
    return im;
}

inline void write_frame(const fs::path& root, const SimFrame& f) {
    const std::string txt = f.id + ".txt", png = f.id + ".png";
    io::write_png(root / "image_2" / png, to_image(f), {.fast = true});
    kitti::write_labels(root / "label_2" / txt, f.labels);
    kitti::write_calib(root / "calib" / txt, f.camera);
    kitti::write_labels(root / "lidar" / txt, f.lidar);
    kitti::write_labels(root / "map" / txt, f.map);
    write_radar(root / "radar" / txt, f.radar);
    write_depth_png(root / "depth" / png, DepthMap{f.width, f.height, f.depth});
}

// Which frames go to val: a seeded shuffle picks round(val_fraction * frames) of them.
inline std::vector<bool> validation_frames(int frames, double val_fraction, std::uint64_t seed) {
    std::vector<int> order(frames);
    for (int i = 0; i < frames; ++i) order[i] = i;
    Rng rng(seed ^ 0x5a17ULL);
    for (int i = frames - 1; i > 0; --i) std::swap(order[i], order[rng.below(std::uint64_t(i) + 1)]);
    std::vector<bool> val(frames, false);
    const int n_val = int(std::lround(val_fraction * frames));
    for (int i = 0; i < n_val; ++i) val[order[i]] = true;
    return val;
}

namespace detail {

// Readies `root` for a world: refuses a folder of other files and creates it.
inline void check_world_root(const fs::path& root) {
    // world.json is the completion marker: removed first (with the old split lists, by
    // remove_world_index once the writer's lock is held), written last, so that a run killed
    // midway never leaves an old marker or index beside new files; a lock refuses a second writer.
    // Only an r4d world (world.json, or the lock file of a writer that stopped) is rewritten: a
    // folder of other files (a KITTI root) would lose its labels and calibration.
    std::error_code error;
    const bool other_files = fs::is_directory(root, error) && !fs::is_empty(root, error) &&
                             !fs::exists(root / "world.json", error) && !fs::exists(root / ".r4d-sim.lock", error);
    require(!other_files, root.string(), "the folder holds files and is not an r4d world (no world.json): ",
            "refusing to write a world over them");
    fs::create_directories(root, error);
    require(!error, root.string(), "cannot create the world's folder: ", error.message());
}

inline void remove_world_index(const fs::path& root) {
    for (const fs::path& old : {root / "world.json", root / "ImageSets" / "train.txt", root / "ImageSets" / "val.txt",
                               root / "ImageSets" / "trainval.txt"}) {  // the marker and the old index
        std::error_code ec;
        fs::remove(old, ec);
        require(!ec, old.string(), "cannot remove the previous run's file: ", ec.message());
    }
}

// Kept after the run: beside no world.json it marks a world whose writer stopped midway.
inline constexpr const char* world_lock = ".r4d-sim.lock";
inline constexpr const char* world_busy = "another process is writing a world into this folder";

inline void write_split_lists(const fs::path& root, const std::vector<std::string>& ids, const std::vector<bool>& is_val) {
    std::string train, val, all;
    for (std::size_t i = 0; i < ids.size(); ++i) {
        (is_val[i] ? val : train) += ids[i] + '\n';
        all += ids[i] + '\n';
    }
    io::write_text_atomically(root / "ImageSets" / "train.txt", train);
    io::write_text_atomically(root / "ImageSets" / "val.txt", val);
    io::write_text_atomically(root / "ImageSets" / "trainval.txt", all);
}

}  // namespace detail

// Generates and writes `frames` frames; `progress(done)` is called after each one.
inline void write_dataset(const fs::path& root, const WorldSettings& cfg, std::uint64_t seed, int frames,
                          double val_fraction, const std::function<void(int)>& progress = {}) {
    cfg.validate();
    require(frames > 0, "sim::write_dataset", "need at least one frame, got ", frames);
    require(val_fraction >= 0 && val_fraction <= 1, "sim::write_dataset", "val fraction ", val_fraction,
            " outside [0, 1]");
    detail::check_world_root(root);
    const io::FileLock lock(root / detail::world_lock, detail::world_busy);
    detail::remove_world_index(root);
    Renderer renderer;
    std::vector<std::string> ids;
    for (int i = 0; i < frames; ++i) {
        const SimFrame f = generate_frame(cfg, seed, i, renderer);
        write_frame(root, f);
        ids.push_back(f.id);
        if (progress) progress(i + 1);
    }
    detail::write_split_lists(root, ids, validation_frames(frames, val_fraction, seed));
    const nlohmann::json world = {{"format_version", world_format_version},
                                  {"generator", "r4d-sim"},
                                  {"seed", seed},
                                  {"frames", frames},
                                  {"val_fraction", val_fraction},
                                  {"settings", to_json(cfg)}};
    io::write_text_atomically(root / "world.json", world.dump(2) + '\n');
}

inline std::string sequence_id(int index) {
    char buffer[16];
    std::snprintf(buffer, sizeof buffer, "%04d", index);
    return buffer;
}

// The calibration a drive writes: P2, and the IMU and LiDAR at the camera with the usual axes
// (x forward, y left, z up), so that the oxts poses turn into camera poses as KITTI's do.
inline kitti::Calibration drive_calibration(const Camera& p2) {
    kitti::Calibration c;
    c.p2 = p2;
    c.r0_rect = kitti::Matrix33::Identity();
    kitti::Matrix34 velo = kitti::Matrix34::Zero();
    velo(0, 1) = -1, velo(1, 2) = -1, velo(2, 0) = 1;
    c.tr_velo_to_cam = velo;
    c.tr_imu_to_velo = kitti::Matrix34::Identity();
    return c;
}

// What a sequence world says of its tracks (written to world.json): far labels (beyond the LiDAR
// range) and those of them whose track had a LiDAR detection in an earlier frame.
struct SequenceStatistics {
    long frames = 0, labels = 0, tracks = 0, far_labels = 0, far_measured_before = 0;
    double far_measured_share() const { return far_labels ? double(far_measured_before) / double(far_labels) : 0; }
};

// Writes drive `sequence` into a tracking root, adding to `stats`.
inline void write_sequence(const fs::path& root, const WorldSettings& cfg, const SequenceSettings& timing,
                           std::uint64_t seed, int sequence, Renderer& renderer, SequenceStatistics& stats) {
    const Drive drive = generate_drive(cfg, timing, seed, sequence);
    const EgoPath path(drive.road, drive.yaw0, drive.ego_speed * timing.frames() / timing.rate + 10);
    const std::string seq = sequence_id(sequence), txt = seq + ".txt";
    std::vector<kitti::TrackedObject> labels, lidar;
    std::vector<kitti::Oxts> oxts;
    std::vector<int> measured_since;  // per track id: the first frame it was measured by LiDAR, or -1
    const auto measured = [&](int track) -> int& {
        if (std::size_t(track) >= measured_since.size()) measured_since.resize(std::size_t(track) + 1, -1);
        return measured_since[std::size_t(track)];
    };
    std::vector<bool> seen;
    for (int i = 0; i < timing.frames(); ++i) {
        const SequenceFrame f = generate_sequence_frame(cfg, drive, path, seed, sequence, i, renderer);
        const fs::path image = fs::path(seq) / (f.frame.id + ".png"), side = fs::path(seq) / (f.frame.id + ".txt");
        io::write_png(root / "image_02" / image, to_image(f.frame), {.fast = true});
        kitti::write_labels(root / "map" / side, f.frame.map);
        write_radar(root / "radar" / side, f.frame.radar);
        write_depth_png(root / "depth" / image, DepthMap{f.frame.width, f.frame.height, f.frame.depth});
        for (const auto& t : f.labels) {
            if (t.object.distance() > cfg.lidar_range) {
                ++stats.far_labels;
                const int first = measured(t.track_id);
                stats.far_measured_before += first >= 0 && first < i;
            }
            if (std::size_t(t.track_id) >= seen.size()) seen.resize(std::size_t(t.track_id) + 1, false);
            stats.tracks += !seen[std::size_t(t.track_id)];
            seen[std::size_t(t.track_id)] = true;
        }
        for (const auto& t : f.lidar)
            if (measured(t.track_id) < 0) measured(t.track_id) = i;
        labels.insert(labels.end(), f.labels.begin(), f.labels.end());
        lidar.insert(lidar.end(), f.lidar.begin(), f.lidar.end());
        oxts.push_back(f.oxts);
        ++stats.frames;
        stats.labels += long(f.labels.size());
    }
    kitti::write_tracking_labels(root / "label_02" / txt, labels);
    kitti::write_tracking_labels(root / "lidar" / txt, lidar);
    kitti::write_oxts(root / "oxts" / txt, oxts);
    kitti::write_calib(root / "calib" / txt, drive_calibration(drive.camera));
}

// Generates and writes `sequences` drives as a KITTI tracking-format root (label_02, image_02,
// calib, oxts per sequence; the sidecars lidar/<seq>.txt in the tracking format, radar/, map/
// and depth/ per frame); the split lists name sequences. `progress(done)` after each drive.
inline SequenceStatistics write_sequences(const fs::path& root, const WorldSettings& cfg,
                                          const SequenceSettings& timing, std::uint64_t seed, int sequences,
                                          double val_fraction, const std::function<void(int)>& progress = {}) {
    cfg.validate();
    timing.validate();
    require(sequences > 0 && sequences <= 10000, "sim::write_sequences", "need 1..10000 sequences, got ", sequences);
    require(val_fraction >= 0 && val_fraction <= 1, "sim::write_sequences", "val fraction ", val_fraction,
            " outside [0, 1]");
    detail::check_world_root(root);
    const io::FileLock lock(root / detail::world_lock, detail::world_busy);
    detail::remove_world_index(root);
    Renderer renderer;
    SequenceStatistics stats;
    std::vector<std::string> ids;
    for (int s = 0; s < sequences; ++s) {
        write_sequence(root, cfg, timing, seed, s, renderer, stats);
        ids.push_back(sequence_id(s));
        if (progress) progress(s + 1);
    }
    detail::write_split_lists(root, ids, validation_frames(sequences, val_fraction, seed));
    const nlohmann::json world = {
        {"format_version", world_format_version},
        {"generator", "r4d-sim"},
        {"format", "kitti_tracking"},
        {"seed", seed},
        {"frames", stats.frames},
        {"sequences", {{"count", sequences}, {"length_s", timing.length}, {"rate_hz", timing.rate},
                       {"frames_per_sequence", timing.frames()}}},
        {"val_fraction", val_fraction},
        {"settings", to_json(cfg)},
        {"statistics", {{"labels", stats.labels}, {"tracks", stats.tracks}, {"far_labels", stats.far_labels},
                        {"far_labels_measured_before", stats.far_measured_before},
                        {"far_measured_share", stats.far_measured_share()}}}};
    io::write_text_atomically(root / "world.json", world.dump(2) + '\n');
    return stats;
}

}  // namespace r4d::sim
