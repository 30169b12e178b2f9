#pragma once
// KITTI tracking format (the devkit_tracking readme), read and written as strictly as the object
// format (io/kitti.hpp):
//   label_02/<seq>.txt  one object per line: frame, track id, then the 15 label_2 fields (type ..
//                       rotation_y) and an optional score; truncation is a level (0, 1, 2), and
//                       DontCare lines have the track id -1
//   oxts/<seq>.txt      one line per frame: the GPS/IMU's 30 values (lat, lon, alt, roll, pitch,
//                       yaw, velocities, accelerations, rates, accuracies, status)
//   calib/<seq>.txt     as calib/ of the object format (R_rect, Tr_velo_cam, Tr_imu_velo spelt as
//                       tracking spells them)
// and the ego poses the devkit derives from the oxts (convertOxtsToPose.m), in the camera frame.
#include "r4d/core/eigen.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <filesystem>
#include <numbers>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/core/object.hpp"
#include "r4d/io/atomic_file.hpp"
#include "r4d/io/file.hpp"
#include "r4d/io/kitti.hpp"

namespace r4d::kitti {

// ---------------------------------------------------------------------------------------------
// label_02 files.

struct TrackedObject {
    int frame = 0;      // within the sequence, from 0
    int track_id = -1;  // unique within the sequence; -1 for DontCare
    Object3D object;    // object.truncated holds the tracking format's level: 0, 1 or 2
};

inline constexpr std::array<std::string_view, 2> tracking_fields = {"frame", "track_id"};
// A sequence longer than this many frames (KITTI's longest has 1106) or a track id beyond this
// is not a recording: refused before it takes memory.
inline constexpr int max_tracking_frame = 1'000'000, max_track_id = 1'000'000;
inline constexpr std::size_t max_tracking_lines = 10'000'000;

inline TrackedObject parse_tracking_line(std::string_view line, std::string_view where,
                                         std::span<const std::string_view> classes = object_classes,
                                         bool detection = false) {
    const auto tokens = detail::split_tokens(line);
    require(!tokens.empty(), where, "empty line");
    require(tokens.size() == 17 || tokens.size() == 18, where, "expected 17 fields (18 with score), got ",
            tokens.size(), ": '", line, "'");
    TrackedObject t;
    t.frame = detail::parse_int(tokens[0], where, detail::LabelField{tracking_fields[0], 1});
    t.track_id = detail::parse_int(tokens[1], where, detail::LabelField{tracking_fields[1], 2});
    require(t.frame >= 0 && t.frame <= max_tracking_frame, where, "field 1 'frame': ", tokens[0], " outside 0..",
            max_tracking_frame);
    t.object = detail::parse_object_fields(std::span(tokens).subspan(2), where,
                                           LabelSyntax{classes, detection, 2, /*truncation_levels=*/true});
    if (t.object.is_dont_care())
        require(t.track_id == -1, where, "field 2 'track_id': a DontCare region has the track id -1, got ", tokens[1]);
    else
        require(t.track_id >= 0 && t.track_id <= max_track_id, where, "field 2 'track_id': ", tokens[1], " outside 0..",
                max_track_id);
    return t;
}

// Parses a whole label_02 file; `source` names it in errors. Lines may come in any frame order
// (the devkit's are sorted); one track id twice in one frame is an error.
inline std::vector<TrackedObject> parse_tracking_labels(std::string_view text, std::string_view source,
                                                        std::span<const std::string_view> classes = object_classes,
                                                        bool detection = false) {
    const auto lines = detail::split_lines(text);
    require(lines.size() <= max_tracking_lines, source, lines.size(), " lines: over the limit of ", max_tracking_lines);
    std::vector<TrackedObject> objects;
    objects.reserve(lines.size());
    for (std::size_t i = 0; i < lines.size(); ++i)
        objects.push_back(parse_tracking_line(lines[i], detail::location(source, i + 1), classes, detection));
    std::vector<std::size_t> order(objects.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
        const auto key = [&](std::size_t i) { return std::pair(objects[i].frame, objects[i].track_id); };
        return key(a) < key(b) || (key(a) == key(b) && a < b);
    });
    for (std::size_t k = 1; k < order.size(); ++k) {
        const TrackedObject &a = objects[order[k - 1]], &b = objects[order[k]];
        require(a.track_id == -1 || a.frame != b.frame || a.track_id != b.track_id,
                detail::location(source, order[k] + 1), "track ", b.track_id, " appears twice in frame ", b.frame,
                " (also line ", order[k - 1] + 1, ")");
    }
    return objects;
}

inline std::vector<TrackedObject> read_tracking_labels(const fs::path& path,
                                                       std::span<const std::string_view> classes = object_classes) {
    return parse_tracking_labels(io::read_file(path, "tracking label file"), path.string(), classes);
}

// Six decimals, as the devkit's files have them (the shortest exact digits where six would round).
inline std::string format_tracking_line(const TrackedObject& t) {
    require(t.object.is_dont_care() ? t.track_id == -1 : t.track_id >= 0, "kitti::format_tracking_labels",
            "track id ", t.track_id, " for a ", t.object.type, " (DontCare has -1, objects 0 and up)");
    require(t.frame >= 0, "kitti::format_tracking_labels", "negative frame ", t.frame);
    return std::to_string(t.frame) + ' ' + std::to_string(t.track_id) + ' ' +
           detail::format_object_fields(t.object, /*tracking=*/true);
}

inline std::string format_tracking_labels(std::span<const TrackedObject> objects) {
    std::string text;
    for (const TrackedObject& t : objects) text += format_tracking_line(t) + '\n';
    return text;
}

inline void write_tracking_labels(const fs::path& path, std::span<const TrackedObject> objects) {
    io::write_text_atomically(path, format_tracking_labels(objects));
}

// The tracking format's truncation level of a share of the box outside the image: 0 inside, 1
// truncated, 2 (almost) out of the image.
inline int truncation_level(double truncated_share) {
    return truncated_share < 0.01 ? 0 : truncated_share < 0.99 ? 1 : 2;
}

// ---------------------------------------------------------------------------------------------
// oxts files: the GPS/IMU of KITTI's raw recordings, one line of 30 values per frame.

inline constexpr std::array<std::string_view, 30> oxts_fields = {
    "lat", "lon", "alt", "roll", "pitch", "yaw", "vn", "ve", "vf", "vl", "vu", "ax", "ay", "az", "af",
    "al", "au", "wx", "wy", "wz", "wf", "wl", "wu", "pos_accuracy", "vel_accuracy", "navstat", "numsats",
    "posmode", "velmode", "orimode"};

struct Oxts {
    double lat = 0, lon = 0, alt = 0;     // degrees, degrees, metres
    double roll = 0, pitch = 0, yaw = 0;  // radians: 0 level; pitch positive front down; yaw 0 east, ccw
    double vn = 0, ve = 0, vf = 0, vl = 0, vu = 0;                 // m/s: north, east, forward, left, up
    double ax = 0, ay = 0, az = 0, af = 0, al = 0, au = 0;         // m/s^2
    double wx = 0, wy = 0, wz = 0, wf = 0, wl = 0, wu = 0;         // rad/s
    double pos_accuracy = 0, vel_accuracy = 0;                     // metres, m/s
    int navstat = 0, numsats = 0, posmode = 0, velmode = 0, orimode = 0;

    std::array<double*, 25> reals() {
        return {&lat, &lon, &alt, &roll, &pitch, &yaw, &vn, &ve, &vf, &vl, &vu, &ax, &ay,
                &az, &af, &al, &au, &wx, &wy, &wz, &wf, &wl, &wu, &pos_accuracy, &vel_accuracy};
    }
    std::array<int*, 5> integers() { return {&navstat, &numsats, &posmode, &velmode, &orimode}; }
};

inline Oxts parse_oxts_line(std::string_view line, std::string_view where) {
    const auto tokens = detail::split_tokens(line);
    require(!tokens.empty(), where, "empty line");
    require(tokens.size() == oxts_fields.size(), where, "expected ", oxts_fields.size(), " oxts fields, got ",
            tokens.size());
    Oxts o;
    std::size_t i = 0;
    for (double* v : o.reals()) {
        *v = detail::parse_double(tokens[i], where, detail::LabelField{oxts_fields[i], i + 1});
        ++i;
    }
    for (int* v : o.integers()) {
        *v = detail::parse_int(tokens[i], where, detail::LabelField{oxts_fields[i], i + 1});
        ++i;
    }
    require(std::abs(o.lat) < 85, where, "field 1 'lat': ", tokens[0], " degrees is not a latitude the devkit's "
            "Mercator projection takes (|lat| < 85)");
    require(std::abs(o.lon) <= 180, where, "field 2 'lon': ", tokens[1], " degrees outside [-180, 180]");
    require(std::abs(o.alt) <= 1e5, where, "field 3 'alt': ", tokens[2], " m is not an altitude (|alt| <= 100 km)");
    return o;
}

inline std::vector<Oxts> parse_oxts(std::string_view text, std::string_view source) {
    const auto lines = detail::split_lines(text);
    require(!lines.empty(), source, "no oxts lines");
    require(lines.size() <= std::size_t(max_tracking_frame) + 1, source, lines.size(), " lines: over the limit of ",
            max_tracking_frame + 1, " frames");
    std::vector<Oxts> out;
    out.reserve(lines.size());
    for (std::size_t i = 0; i < lines.size(); ++i) out.push_back(parse_oxts_line(lines[i], detail::location(source, i + 1)));
    return out;
}

inline std::vector<Oxts> read_oxts(const fs::path& path) { return parse_oxts(io::read_file(path, "oxts file"), path.string()); }

inline std::string format_oxts(std::span<const Oxts> records) {
    std::string text;
    for (Oxts o : records) {
        std::string line;
        for (double* v : o.reals()) line += (line.empty() ? "" : " ") + detail::format_shortest(*v);
        for (int* v : o.integers()) line += ' ' + std::to_string(*v);
        text += line + '\n';
    }
    return text;
}

inline void write_oxts(const fs::path& path, std::span<const Oxts> records) {
    io::write_text_atomically(path, format_oxts(records));
}

// ---------------------------------------------------------------------------------------------
// Ego poses from the oxts, as the devkit computes them (convertOxtsToPose.m): a Mercator projection
// scaled by the first frame's latitude, the altitude, and R = Rz(yaw) Ry(pitch) Rx(roll); pose i
// maps the IMU frame (x forward, y left, z up) of frame i to that of frame 0.

inline constexpr double earth_radius = 6378137.0;  // metres, the devkit's

inline Eigen::Vector2d mercator(double lat, double lon, double scale) {
    constexpr double deg = std::numbers::pi / 180;
    return {scale * lon * deg * earth_radius, scale * earth_radius * std::log(std::tan((90 + lat) * deg / 2))};
}

// The latitude and longitude whose projection is `m` (the inverse of mercator).
inline std::pair<double, double> inverse_mercator(const Eigen::Vector2d& m, double scale) {
    constexpr double deg = std::numbers::pi / 180;
    const double lon = m.x() / (scale * earth_radius * deg);
    const double lat = 2 * std::atan(std::exp(m.y() / (scale * earth_radius))) / deg - 90;
    return {lat, lon};
}

inline std::vector<Eigen::Isometry3d> imu_poses(std::span<const Oxts> oxts) {
    std::vector<Eigen::Isometry3d> poses;
    if (oxts.empty()) return poses;
    const double scale = std::cos(oxts[0].lat * std::numbers::pi / 180);
    Eigen::Isometry3d first_inverse = Eigen::Isometry3d::Identity();
    for (std::size_t i = 0; i < oxts.size(); ++i) {
        const Oxts& o = oxts[i];
        Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
        p.linear() = (Eigen::AngleAxisd(o.yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(o.pitch, Eigen::Vector3d::UnitY()) *
                      Eigen::AngleAxisd(o.roll, Eigen::Vector3d::UnitX()))
                         .toRotationMatrix();
        p.translation() << mercator(o.lat, o.lon, scale), o.alt;
        if (i == 0) first_inverse = p.inverse();
        poses.push_back(first_inverse * p);
    }
    return poses;
}

// The rectified camera frame (labels' x right, y down, z forward) from the IMU frame:
// R_rect Tr_velo_cam Tr_imu_velo where the calibration has them, else the axes alone (the camera
// at the IMU, looking forward).
inline Eigen::Isometry3d camera_from_imu(const Calibration& c) {
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    if (c.r0_rect && c.tr_velo_to_cam && c.tr_imu_to_velo) {
        const auto rigid = [](const Matrix34& m) {
            Eigen::Isometry3d r = Eigen::Isometry3d::Identity();
            r.matrix().topRows<3>() = m;
            return r;
        };
        Eigen::Isometry3d rect = Eigen::Isometry3d::Identity();
        rect.linear() = *c.r0_rect;
        return rect * rigid(*c.tr_velo_to_cam) * rigid(*c.tr_imu_to_velo);
    }
    t.linear() << 0, -1, 0,  //
        0, 0, -1,            //
        1, 0, 0;
    return t;
}

// Pose i: the camera frame of frame i to the camera frame of frame 0 (a point p seen at frame i
// is at poses[i] * p in frame 0's camera coordinates).
inline std::vector<Eigen::Isometry3d> camera_poses(std::span<const Oxts> oxts, const Calibration& c) {
    const Eigen::Isometry3d cam = camera_from_imu(c), imu = cam.inverse();
    std::vector<Eigen::Isometry3d> poses = imu_poses(oxts);
    for (auto& p : poses) p = cam * p * imu;
    return poses;
}

}  // namespace r4d::kitti
