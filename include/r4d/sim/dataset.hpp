#pragma once
// Writes the synthetic world as a KITTI object-format root (image_2, label_2, calib, ImageSets)
// with its sidecars (lidar, radar, map, depth) and world.json. The same settings and seed give
// byte-identical files.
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
#include "r4d/io/png.hpp"
#include "r4d/sim/frame.hpp"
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

// Generates and writes `frames` frames; `progress(done)` is called after each one.
inline void write_dataset(const fs::path& root, const WorldSettings& cfg, std::uint64_t seed, int frames,
                          double val_fraction, const std::function<void(int)>& progress = {}) {
    cfg.validate();
    require(frames > 0, "sim::write_dataset", "need at least one frame, got ", frames);
    require(val_fraction >= 0 && val_fraction <= 1, "sim::write_dataset", "val fraction ", val_fraction,
            " outside [0, 1]");
    // world.json is the completion marker: removed first (with the old split lists), written
    // last, so that a run killed midway never leaves an old marker or index beside new files;
    // a lock refuses a second writer.
    // Only an r4d world (world.json, or the lock file of a writer that stopped) is rewritten: a
    // folder of other files (a KITTI root) would lose its labels and calibration.
    std::error_code error;
    const bool other_files = fs::is_directory(root, error) && !fs::is_empty(root, error) &&
                             !fs::exists(root / "world.json", error) && !fs::exists(root / ".r4d-sim.lock", error);
    require(!other_files, root.string(), "the folder holds files and is not an r4d world (no world.json): ",
            "refusing to write a world over them");
    fs::create_directories(root, error);
    require(!error, root.string(), "cannot create the world's folder: ", error.message());
    // Kept after the run: beside no world.json it marks a world whose writer stopped midway.
    const io::FileLock lock(root / ".r4d-sim.lock", "another process is writing a world into this folder");
    for (const fs::path& old : {root / "world.json", root / "ImageSets" / "train.txt", root / "ImageSets" / "val.txt",
                               root / "ImageSets" / "trainval.txt"}) {  // the marker and the old index
        std::error_code ec;
        fs::remove(old, ec);
        require(!ec, old.string(), "cannot remove the previous run's file: ", ec.message());
    }
    Renderer renderer;
    std::string train, val;
    const auto is_val = validation_frames(frames, val_fraction, seed);
    for (int i = 0; i < frames; ++i) {
        const SimFrame f = generate_frame(cfg, seed, i, renderer);
        write_frame(root, f);
        (is_val[i] ? val : train) += f.id + '\n';
        if (progress) progress(i + 1);
    }
    io::write_text_atomically(root / "ImageSets" / "train.txt", train);
    io::write_text_atomically(root / "ImageSets" / "val.txt", val);
    io::write_text_atomically(root / "ImageSets" / "trainval.txt", [&] {
        std::string all;
        for (int i = 0; i < frames; ++i) all += frame_id(i) + '\n';
        return all;
    }());
    const nlohmann::json world = {{"format_version", world_format_version},
                                  {"generator", "r4d-sim"},
                                  {"seed", seed},
                                  {"frames", frames},
                                  {"val_fraction", val_fraction},
                                  {"settings", to_json(cfg)}};
    io::write_text_atomically(root / "world.json", world.dump(2) + '\n');
}

}  // namespace r4d::sim
