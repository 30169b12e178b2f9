#pragma once
// The world's sensors, all reading the same rendered scene: a scanning LiDAR (64 beams from +2 to
// -24.8 degrees, like KITTI's HDL-64E, co-located with the camera) whose beams hit whatever the
// ID buffer shows at their pixel; LiDAR object detections within an effective range; radar returns
// (accurate range, coarse azimuth, no height) up to ~200 m.
#include "r4d/core/eigen.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <optional>
#include <vector>

#include "r4d/core/box.hpp"
#include "r4d/core/object.hpp"
#include "r4d/core/random.hpp"
#include "r4d/sim/geometry.hpp"
#include "r4d/sim/render.hpp"
#include "r4d/sim/sidecars.hpp"
#include "r4d/sim/world.hpp"

namespace r4d::sim {

struct LidarScan {
    std::vector<std::uint16_t> depth;  // H x W, KITTI depth-map units: metres * 256, 0 = no return
    std::vector<int> hits;             // per scene actor: beams that returned from it
};

namespace detail {

// Distance along a ray from the origin (unit direction d) to an Object3D's box, if it hits.
inline std::optional<double> ray_box(const Eigen::Vector3d& d, const Object3D& o) {
    const double c = std::cos(o.rotation_y), s = std::sin(o.rotation_y);
    const Eigen::Vector3d along(c, 0, -s), across(s, 0, c), up(0, -1, 0);
    const Eigen::Vector3d centre = o.location + 0.5 * o.height * up;
    const std::array<Eigen::Vector3d, 3> axes{along, up, across};
    const std::array<double, 3> half{0.5 * o.length, 0.5 * o.height, 0.5 * o.width};
    double t0 = 0, t1 = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 3; ++i) {
        const double o_i = -centre.dot(axes[i]), d_i = d.dot(axes[i]);
        if (std::abs(d_i) < 1e-12) {
            if (std::abs(o_i) > half[i]) return std::nullopt;
            continue;
        }
        double a = (-half[i] - o_i) / d_i, b = (half[i] - o_i) / d_i;
        if (a > b) std::swap(a, b);
        t0 = std::max(t0, a), t1 = std::min(t1, b);
        if (t0 > t1) return std::nullopt;
    }
    return t0;
}

// Distance along a camera-frame ray to the road surface (fixed-point on the road's elevation).
inline std::optional<double> ray_ground(const Scene& sc, const Eigen::Vector3d& d, double max_range) {
    const Eigen::Vector3d origin = sc.pose.to_world(Eigen::Vector3d::Zero());
    const Eigen::Vector3d dir = sc.pose.to_world(d) - origin;
    if (dir.y() <= 1e-6) return std::nullopt;  // at or above the horizon
    double t = -origin.y() / dir.y();
    for (int i = 0; i < 6 && t < 2 * max_range; ++i) t = (-sc.road.elevation(origin.z() + t * dir.z()) - origin.y()) / dir.y();
    if (!(t > 0) || t > max_range) return std::nullopt;
    return t;
}

}  // namespace detail

// Casts the LiDAR's beams through the rendered scene.
inline LidarScan scan_lidar(const Scene& sc, const Rendering& r, double max_range, Rng& rng) {
    LidarScan scan;
    scan.depth.assign(std::size_t(sc.width) * std::size_t(sc.height), 0);
    scan.hits.assign(sc.actors.size(), 0);
    const Camera& cam = sc.camera;
    const double half_fov = std::atan(std::max(cam.cx(), sc.width - cam.cx()) / cam.fx());
    const double deg = std::numbers::pi / 180;
    for (int beam = 0; beam < 64; ++beam) {
        const double el = (2.0 - beam * (26.8 / 63)) * deg;
        for (double az = -half_fov; az <= half_fov; az += 0.16 * deg) {
            const Eigen::Vector3d d(std::cos(el) * std::sin(az), -std::sin(el), std::cos(el) * std::cos(az));
            const double u = cam.cx() + cam.fx() * d.x() / d.z(), v = cam.cy() + cam.fy() * d.y() / d.z();
            if (u < 0 || v < 0 || u >= sc.width || v >= sc.height) continue;
            const std::uint16_t id = r.id_at(u, v);
            std::optional<double> t =
                id > 0 ? detail::ray_box(d, sc.actors[id - 1].object) : detail::ray_ground(sc, d, max_range);
            if (!t || *t > max_range) continue;
            if (id > 0) ++scan.hits[id - 1];
            const double z = (*t + rng.normal(0, 0.02)) * d.z();
            const auto value = std::uint16_t(std::clamp(std::lround(z * 256.0), 1L, 65535L));
            auto& px = scan.depth[std::size_t(v) * std::size_t(sc.width) + std::size_t(u)];
            if (px == 0 || value < px) px = value;
        }
    }
    return scan;
}

// LiDAR detections of labelled objects within `range`: detected when at least 3 beams returned
// from the object (so occlusion drops them), with 97 % probability; the location is scaled along
// its line of sight by a range error of 0.05 m + 0.2 % of the range; the score grows with the hits.
// `detected`, where given, receives the index in `labels` of each detection (a tracker's association).
inline std::vector<Object3D> detect_lidar(const std::vector<Object3D>& labels, const std::vector<int>& label_actor,
                                          const LidarScan& scan, double range, Rng& rng,
                                          std::vector<std::size_t>* detected = nullptr) {
    std::vector<Object3D> out;
    for (std::size_t i = 0; i < labels.size(); ++i) {
        const Object3D& o = labels[i];
        const int hits = scan.hits[label_actor[i]];
        const bool seen = rng.bernoulli(0.97);
        const double err = rng.normal();
        if (o.location.z() > range || hits < 3 || !seen) continue;
        Object3D d = o;
        const double dist = o.location.norm();
        d.location *= 1.0 + err * (0.05 + 0.002 * dist) / dist;
        d.score = 1.0 - std::exp(-hits / 8.0);
        out.push_back(std::move(d));
        if (detected) detected->push_back(i);
    }
    return out;
}

inline double radar_cross_section(const std::string& type) {
    return type == "Truck" ? 20.0 : type == "Van" ? 13.0 : 10.0;
}

// Radar returns of labelled vehicles up to `range`: needs some line of sight (visible share
// >= 0.15), detection probability falls from 95 % to 75 % at the maximum range.
inline std::vector<RadarReturn> detect_radar(const std::vector<Object3D>& labels,
                                             const std::vector<double>& visible_fraction, double range, Rng& rng) {
    constexpr double range_sigma = 0.15, azimuth_sigma = 1.0 * std::numbers::pi / 180;
    std::vector<RadarReturn> out;
    for (std::size_t i = 0; i < labels.size(); ++i) {
        const Object3D& o = labels[i];
        const double r = std::hypot(o.location.x(), o.location.z());
        const bool seen = rng.bernoulli(0.95 - 0.2 * std::min(1.0, r / range));
        const double nr = rng.normal(), na = rng.normal(), nc = rng.normal();
        if (r > range || visible_fraction[i] < 0.15 || !seen) continue;
        RadarReturn ret;
        ret.range = r + range_sigma * nr;
        ret.azimuth = std::atan2(o.location.x(), o.location.z()) + azimuth_sigma * na;
        ret.range_sigma = range_sigma;
        ret.azimuth_sigma = azimuth_sigma;
        ret.rcs = radar_cross_section(o.type) + 2.0 * nc;
        ret.box = o.box;
        out.push_back(ret);
    }
    return out;
}

}  // namespace r4d::sim
