#pragma once
// world.json: the settings, seed and frame count a synthetic world was written with, beside its
// KITTI root. Reading it needs no renderer, so data/frames.hpp can use it without Cairo.
#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "r4d/core/error.hpp"
#include "r4d/io/file.hpp"
#include "r4d/sim/world.hpp"

namespace r4d::sim {

namespace fs = std::filesystem;

inline constexpr int world_format_version = 1;

inline nlohmann::json to_json(const WorldSettings& c) {
    const auto range = [](const Range& r) { return nlohmann::json::array({r.lo, r.hi}); };
    return {{"width", c.width},
            {"height", c.height},
            {"supersample", c.supersample},
            {"lighting", std::string(to_string(c.lighting))},
            {"lidar_range", c.lidar_range},
            {"lidar_max_range", c.lidar_max_range},
            {"radar_range", c.radar_range},
            {"map_range", c.map_range},
            {"distance", range(c.distance)},
            {"focal_scale", range(c.focal_scale)},
            {"camera_height", range(c.camera_height)},
            {"max_pitch_deg", c.max_pitch_deg},
            {"near_range", c.near_range},
            {"near_vehicles", range(c.near_vehicles)},
            {"far_vehicles", range(c.far_vehicles)}};
}

inline WorldSettings settings_from_json(const nlohmann::json& j, std::string_view where) {
    try {
        WorldSettings c;
        const auto range = [&](const char* key) { return Range{j.at(key).at(0).get<double>(), j.at(key).at(1).get<double>()}; };
        c.width = j.at("width").get<int>(), c.height = j.at("height").get<int>();
        c.supersample = j.at("supersample").get<int>();
        c.lighting = parse_lighting(j.at("lighting").get<std::string>());
        c.lidar_range = j.at("lidar_range").get<double>();
        c.lidar_max_range = j.at("lidar_max_range").get<double>();
        c.radar_range = j.at("radar_range").get<double>();
        c.map_range = j.at("map_range").get<double>();
        c.distance = range("distance"), c.focal_scale = range("focal_scale");
        c.camera_height = range("camera_height");
        c.max_pitch_deg = j.at("max_pitch_deg").get<double>();
        c.near_range = j.at("near_range").get<double>();
        c.near_vehicles = range("near_vehicles"), c.far_vehicles = range("far_vehicles");
        c.validate();
        return c;
    } catch (const nlohmann::json::exception& e) {
        throw Error(where, std::string("bad world settings: ") + e.what());
    }
}

struct WorldInfo {
    WorldSettings settings;
    std::uint64_t seed = 0;
    int frames = 0;
    double val_fraction = 0;  // the share of frames (or drives) in val
};

inline WorldInfo read_world_json(const fs::path& root) {
    const fs::path path = root / "world.json";
    nlohmann::json j;
    try {
        j = nlohmann::json::parse(io::read_file(path, "world description"));
    } catch (const nlohmann::json::exception& e) {
        throw Error(path.string(), std::string("not valid JSON: ") + e.what());
    }
    try {
        require(j.is_object() && j.value("format_version", 0) == world_format_version, path.string(),
                "unsupported format_version (expected ", world_format_version, ")");
        WorldInfo w;
        w.settings = settings_from_json(j.at("settings"), path.string());
        w.seed = j.at("seed").get<std::uint64_t>();
        w.frames = j.at("frames").get<int>();
        require(w.frames > 0, path.string(), "frames must be positive, got ", w.frames);
        w.val_fraction = j.at("val_fraction").get<double>();
        require(w.val_fraction >= 0 && w.val_fraction <= 1, path.string(), "val_fraction must be in [0, 1], got ",
                w.val_fraction);
        return w;
    } catch (const nlohmann::json::exception& e) {
        throw Error(path.string(), std::string("bad world description: ") + e.what());
    }
}

}  // namespace r4d::sim
