#pragma once
// The synthetic world's sensor sidecars beside a KITTI root, written and read back:
//   lidar/<id>.txt  LiDAR detections within the effective range: label_2 lines with a score
//   map/<id>.txt    landmarks (Pole, Sign) with their exact 3D boxes: label_2 lines
//   radar/<id>.txt  radar returns: "range azimuth range_sigma azimuth_sigma rcs x1 y1 x2 y2"
//   depth/<id>.png  sparse projected LiDAR depth: 16-bit grey PNG, metres * 256, 0 = no return
// Numbers are written with the shortest digits that read back to the same double (lossless).
// Reading needs no renderer (data/frames.hpp uses this header without Cairo).
#include <png.h>

#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "r4d/core/box.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/object.hpp"
#include "r4d/io/atomic_file.hpp"
#include "r4d/io/file.hpp"
#include "r4d/io/kitti.hpp"
#include "r4d/io/png.hpp"

namespace r4d::sim {

namespace fs = std::filesystem;

// One radar return. Range and azimuth are measured at the object's centre in the camera's
// horizontal plane (azimuth positive to the right, atan2(x, z)); `box` is the image box the
// return was associated with (the object's label box), as radar-camera association gives.
struct RadarReturn {
    double range = 0;          // metres, horizontal
    double azimuth = 0;        // radians
    double range_sigma = 0;    // the sensor's 1-sigma noise, metres
    double azimuth_sigma = 0;  // radians
    double rcs = 0;            // radar cross-section, dBsm
    Box2D box;
    double depth() const { return range * std::cos(azimuth); }
};

inline constexpr std::array<std::string_view, 9> radar_fields = {
    "range", "azimuth", "range_sigma", "azimuth_sigma", "rcs", "bbox_left", "bbox_top", "bbox_right", "bbox_bottom"};

inline std::string format_radar(std::span<const RadarReturn> returns) {
    std::string text;
    char buffer[64];
    for (const RadarReturn& r : returns) {
        const double values[] = {r.range, r.azimuth, r.range_sigma, r.azimuth_sigma, r.rcs,
                                 r.box.x1(), r.box.y1(), r.box.x2(), r.box.y2()};
        for (std::size_t i = 0; i < std::size(values); ++i) {
            require(std::isfinite(values[i]), "sim::format_radar", "non-finite ", radar_fields[i]);
            if (i) text += ' ';
            text.append(buffer, std::to_chars(buffer, buffer + sizeof buffer, values[i]).ptr);
        }
        text += '\n';
    }
    return text;
}

inline std::vector<RadarReturn> parse_radar(std::string_view text, std::string_view source) {
    std::vector<RadarReturn> out;
    const auto lines = kitti::detail::split_lines(text);
    for (std::size_t i = 0; i < lines.size(); ++i) {
        const std::string where = kitti::detail::location(source, i + 1);
        const auto tokens = kitti::detail::split_tokens(lines[i]);
        require(tokens.size() == radar_fields.size(), where, "expected ", radar_fields.size(), " radar fields (",
                "range azimuth range_sigma azimuth_sigma rcs x1 y1 x2 y2), got ", tokens.size());
        double v[9];
        for (std::size_t k = 0; k < 9; ++k)
            v[k] = kitti::detail::parse_double(tokens[k], where, kitti::detail::LabelField{radar_fields[k], k + 1});
        require(v[0] > 0, where, "field 1 'range' must be positive, got ", tokens[0]);
        require(v[2] >= 0 && v[3] >= 0, where, "radar sigmas must not be negative");
        RadarReturn r;
        r.range = v[0], r.azimuth = v[1], r.range_sigma = v[2], r.azimuth_sigma = v[3], r.rcs = v[4];
        r.box = Box2D(v[5], v[6], v[7], v[8], where);
        out.push_back(r);
    }
    return out;
}

inline void write_radar(const fs::path& path, std::span<const RadarReturn> returns) {
    io::write_text_atomically(path, format_radar(returns));
}
inline std::vector<RadarReturn> read_radar(const fs::path& path) {
    return parse_radar(io::read_file(path, "radar file"), path.string());
}

// A sparse depth map in KITTI's depth-benchmark encoding (uint16 = metres * 256, 0 = none).
struct DepthMap {
    int width = 0, height = 0;
    std::vector<std::uint16_t> values;  // row-major H x W
    double metres(int x, int y) const { return values[std::size_t(y) * std::size_t(width) + std::size_t(x)] / 256.0; }
};

// 16-bit grey PNG; libpng's simplified API writes 16-bit rows unchanged (big-endian samples).
// Encoded once into a buffer of the worst-case size, with libpng's fast compression.
inline void write_depth_png(const fs::path& path, const DepthMap& d) {
    require(d.width > 0 && d.height > 0 && d.values.size() == std::size_t(d.width) * std::size_t(d.height),
            path.string(), "depth map of ", d.width, "x", d.height, " holds ", d.values.size(), " values");
    io::detail::encode_png(path, std::size_t(d.width), std::size_t(d.height), PNG_FORMAT_LINEAR_Y, true,
                           d.values.data());
}

inline DepthMap read_depth_png(const fs::path& path) {
    std::size_t width = 0, height = 0;
    DepthMap d;
    d.values = io::detail::decode_png<std::uint16_t>(
        path, "depth PNG", PNG_FORMAT_LINEAR_Y,
        [](png_uint_32 f) {
            const bool gray16 = (f & PNG_FORMAT_FLAG_LINEAR) && !(f & PNG_FORMAT_FLAG_COLOR) && !(f & PNG_FORMAT_FLAG_ALPHA);
            return gray16 ? nullptr : "depth PNG must be 16-bit grey (metres * 256)";
        },
        width, height);
    d.width = int(width), d.height = int(height);
    return d;
}

// All sidecars of one frame.
struct Sidecars {
    std::vector<Object3D> lidar;
    std::vector<RadarReturn> radar;
    std::vector<Object3D> map;
    DepthMap depth;
};

inline Sidecars read_sidecars(const fs::path& root, std::string_view id) {
    const std::string name(id);
    return {kitti::read_labels(root / "lidar" / (name + ".txt")), read_radar(root / "radar" / (name + ".txt")),
            kitti::read_labels(root / "map" / (name + ".txt"), kitti::any_class), read_depth_png(root / "depth" / (name + ".png"))};
}

}  // namespace r4d::sim
