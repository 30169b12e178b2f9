#pragma once
// The synthetic long-range world: settings, the hidden camera pose, the road and the scene of
// one frame (vehicles and landmarks as KITTI boxes in the camera frame).
//
// World frame: origin on the road surface under the camera, x right, y down, z forward along the
// ego lane at the ego vehicle; the road's height and heading at the origin are zero. The camera
// sits `height` above the origin, pitched down by `pitch`; its frame is KITTI's camera frame.
// P2 is the intrinsic projection [K | 0] only: pitch and height are hidden from the model.
#include "r4d/core/eigen.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "r4d/core/camera.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/object.hpp"
#include "r4d/core/random.hpp"
#include "r4d/sim/geometry.hpp"

namespace r4d::sim {

enum class Lighting { day, dawn_dusk, night, mixed };

inline std::string_view to_string(Lighting l) {
    switch (l) {
        case Lighting::day: return "day";
        case Lighting::dawn_dusk: return "dawn_dusk";
        case Lighting::night: return "night";
        case Lighting::mixed: return "mixed";
    }
    return "day";
}

inline Lighting parse_lighting(std::string_view s) {
    for (Lighting l : {Lighting::day, Lighting::dawn_dusk, Lighting::night, Lighting::mixed})
        if (s == to_string(l)) return l;
    throw Error("--lighting", "unknown lighting '" + std::string(s) + "' (day, dawn_dusk, night or mixed)");
}

struct Range {
    double lo = 0, hi = 0;
    double mid() const { return 0.5 * (lo + hi); }
    double sample(Rng& rng) const { return rng.uniform(lo, hi); }
};

struct WorldSettings {
    int width = 640, height = 192;       // image size, pixels
    int supersample = 2;                  // render at this factor, then box-filter down
    Lighting lighting = Lighting::mixed;  // mixed: each frame draws one of the three
    double lidar_range = 40;              // LiDAR detections up to this depth (pseudo long range)
    double lidar_max_range = 120;         // the depth image's beams reach this far
    double radar_range = 200;             // radar returns up to this range
    double map_range = 200;               // landmarks in the map sidecar up to this depth
    Range distance{5, 250};               // vehicle depths
    Range focal_scale{0.52, 0.64};        // fx = fy = focal_scale * width (KITTI: 0.58)
    Range camera_height{1.3, 1.9};        // metres above the road
    double max_pitch_deg = 1.0;           // pitch uniform in [-max, +max]
    double near_range = 40;               // the scene's near zone, independent of the sensors
    Range near_vehicles{2, 7};            // vehicles drawn in [distance.lo, near_range] (count)
    Range far_vehicles{4, 12};            // vehicles drawn in [near_range, distance.hi]

    void validate() const {
        const char* w = "sim::WorldSettings";
        require(width >= 16 && height >= 16 && width <= 8192 && height <= 8192, w, "image size ", width, "x", height,
                " outside 16..8192");
        require(supersample >= 1 && supersample <= 4, w, "supersample ", supersample, " outside 1..4");
        require(lidar_range > distance.lo && lidar_range < distance.hi, w, "lidar range ", lidar_range,
                " must lie inside the vehicle distances (", distance.lo, ", ", distance.hi, ")");
        require(near_range > distance.lo && near_range < distance.hi, w, "near range ", near_range,
                " must lie inside the vehicle distances");
        require(distance.lo >= 3 && distance.lo < distance.hi, w, "bad vehicle distance range");
        require(focal_scale.lo > 0 && focal_scale.lo <= focal_scale.hi, w, "bad focal scale range");
        require(camera_height.lo > 0.3 && camera_height.lo <= camera_height.hi, w, "bad camera height range");
        require(max_pitch_deg >= 0 && max_pitch_deg <= 10, w, "pitch ", max_pitch_deg, " outside 0..10 degrees");
    }
};

// What the camera hides from the model.
struct CameraPose {
    double height = 1.6;  // metres above the road surface under the camera
    double pitch = 0;     // radians, positive looks down

    // World (x right, y down, z forward; origin on the road) to camera frame.
    Eigen::Vector3d to_camera(const Eigen::Vector3d& w) const {
        const double c = std::cos(pitch), s = std::sin(pitch);
        const double y = w.y() + height;
        return {w.x(), c * y - s * w.z(), s * y + c * w.z()};
    }
    Eigen::Vector3d to_world(const Eigen::Vector3d& p) const {
        const double c = std::cos(pitch), s = std::sin(pitch);
        return {p.x(), c * p.y() + s * p.z() - height, -s * p.y() + c * p.z()};
    }
};

// A road of parallel lanes whose centre line curves sideways and up or down with distance s
// (world z): lateral x = offset + k0 s^2/2 + k1 s^3/6, elevation = v0 s^2/2 + v1 s^3/6 (up is +).
struct Road {
    int lanes = 3, oncoming_lanes = 1, ego_lane = 1;
    double lane_width = 3.5;
    double offset = 0;        // centre line x at s = 0 (the camera is on its ego lane's centre)
    double k0 = 0, k1 = 0;    // horizontal curvature and its rate
    double v0 = 0, v1 = 0;    // vertical curvature and its rate

    double half_width() const { return 0.5 * lanes * lane_width; }
    double lane_center(int lane) const { return (lane + 0.5) * lane_width - half_width(); }
    double center_x(double s) const { return offset + 0.5 * k0 * s * s + k1 * s * s * s / 6; }
    double heading(double s) const { return std::atan(k0 * s + 0.5 * k1 * s * s); }
    double elevation(double s) const { return 0.5 * v0 * s * s + v1 * s * s * s / 6; }
    // World point on the surface at distance s and lateral offset u from the centre line.
    Eigen::Vector3d surface(double s, double u) const {
        const double a = heading(s);
        return {center_x(s) + u * std::cos(a), -elevation(s), s - u * std::sin(a)};
    }
};

enum class ActorKind { vehicle, landmark };

// One box in the scene. `object` holds the KITTI geometry (type, h/w/l, bottom-centre location
// in the camera frame, rotation_y); its 2D box, truncation and occlusion are filled in from the
// rendering.
struct Actor {
    Object3D object;
    ActorKind kind = ActorKind::vehicle;
    std::array<double, 3> colour{0.5, 0.5, 0.5};  // body colour, linear 0..1
    bool lights_on = false;                       // night and dusk: head and tail lights glow
};

struct Scene {
    Lighting lighting = Lighting::day;
    CameraPose pose;
    Camera camera;          // P2: intrinsics only
    int width = 0, height = 0;
    Road road;
    std::vector<Actor> actors;  // vehicles first, then landmarks
};

namespace detail {

struct SizePrior {
    const char* type;
    double h, w, l, sh, sw, sl;  // KITTI means and spreads (metres)
};
// KITTI train-split label statistics (rounded).
inline constexpr std::array<SizePrior, 3> size_priors{{
    {"Car", 1.53, 1.63, 3.88, 0.14, 0.10, 0.43},
    {"Van", 2.21, 1.90, 5.08, 0.30, 0.14, 0.50},
    {"Truck", 3.25, 2.59, 10.1, 0.45, 0.22, 2.80},
}};

inline double clamp_normal(Rng& rng, double mean, double sd) {
    return std::clamp(rng.normal(mean, sd), mean - 2.5 * sd, mean + 2.5 * sd);
}

inline std::array<double, 3> body_colour(Rng& rng) {
    // Common car paints: white, black, silver, grey, red, blue, dark green, yellow.
    static constexpr std::array<std::array<double, 3>, 8> paints{{{0.92, 0.92, 0.90}, {0.08, 0.08, 0.09},
                                                                  {0.70, 0.71, 0.73}, {0.42, 0.43, 0.45},
                                                                  {0.70, 0.10, 0.08}, {0.12, 0.22, 0.55},
                                                                  {0.10, 0.30, 0.18}, {0.85, 0.70, 0.15}}};
    auto c = paints[rng.below(paints.size())];
    for (auto& v : c) v = std::clamp(v * rng.uniform(0.85, 1.15), 0.0, 1.0);
    return c;
}

// Heading in the camera's x-z plane of a world direction of travel.
inline double camera_rotation_y(const CameraPose& pose, double world_heading) {
    const Eigen::Vector3d d = pose.to_camera(Eigen::Vector3d(std::sin(world_heading), 0, std::cos(world_heading))) -
                              pose.to_camera(Eigen::Vector3d::Zero());
    return wrap_angle(std::atan2(d.x(), d.z()) - std::numbers::pi / 2);
}

inline Object3D place(const Scene& sc, const char* type, double h, double w, double l, double s, double u,
                      double world_heading) {
    Object3D o;
    o.type = type;
    o.height = h, o.width = w, o.length = l;
    o.location = sc.pose.to_camera(sc.road.surface(s, u));
    o.rotation_y = camera_rotation_y(sc.pose, world_heading);
    o.alpha = wrap_angle(o.rotation_y - std::atan2(o.location.x(), o.location.z()));
    return o;
}

}  // namespace detail

// Draws one frame's scene. Everything random comes from `rng`.
inline Scene generate_scene(const WorldSettings& cfg, Lighting lighting, Rng& rng) {
    cfg.validate();
    Scene sc;
    sc.lighting = lighting;
    sc.width = cfg.width, sc.height = cfg.height;
    const double f = cfg.focal_scale.sample(rng) * cfg.width;
    const double cx = 0.5 * cfg.width + rng.uniform(-0.01, 0.01) * cfg.width;
    const double cy = 0.47 * cfg.height + rng.uniform(-0.01, 0.01) * cfg.height;
    sc.camera = Camera::pinhole(f, f, cx, cy);
    sc.pose.height = cfg.camera_height.sample(rng);
    sc.pose.pitch = rng.uniform(-1, 1) * cfg.max_pitch_deg * std::numbers::pi / 180;

    Road& r = sc.road;
    r.lanes = rng.bernoulli(0.5) ? 3 : 4;
    r.oncoming_lanes = r.lanes / 2;
    r.ego_lane = r.oncoming_lanes + static_cast<int>(rng.below(r.lanes - r.oncoming_lanes));
    r.lane_width = 3.5;
    r.offset = -r.lane_center(r.ego_lane);
    r.k0 = rng.uniform(-1, 1) / 1500;   // radius >= 1.5 km: lateral drift <= ~20 m at 250 m
    r.k1 = rng.uniform(-1, 1) / 4e5;
    r.v0 = rng.uniform(-1, 1) * 2e-5;   // up to ~0.6 m of rise or fall at 250 m
    r.v1 = rng.uniform(-1, 1) * 1e-7;

    // Vehicles: a few near ones (the future references) and more far ones (the long-range targets).
    struct Slot { int lane; double s, l; };
    std::vector<Slot> slots;
    const auto draw_vehicles = [&](int count, double lo, double hi) {
        for (int placed = 0, tries = 0; placed < count && tries < 40 * count; ++tries) {
            const double p = rng.uniform();
            const auto& prior = detail::size_priors[p < 0.78 ? 0 : p < 0.92 ? 1 : 2];
            const double h = detail::clamp_normal(rng, prior.h, prior.sh);
            const double w = detail::clamp_normal(rng, prior.w, prior.sw);
            const double l = detail::clamp_normal(rng, prior.l, prior.sl);
            const int lane = static_cast<int>(rng.below(r.lanes));
            const double s = rng.uniform(lo, hi);
            const double u = r.lane_center(lane) + rng.normal(0, 0.25);
            const bool oncoming = lane < r.oncoming_lanes;
            const double heading = r.heading(s) + rng.normal(0, 0.03) + (oncoming ? std::numbers::pi : 0);
            const bool clash = std::any_of(slots.begin(), slots.end(), [&](const Slot& o) {
                return o.lane == lane && std::abs(o.s - s) < 0.5 * (o.l + l) + 2.0;
            });
            if (clash || (lane == r.ego_lane && s < 0.5 * l + 6)) continue;
            Object3D o = detail::place(sc, prior.type, h, w, l, s, u, heading);
            if (o.location.z() < lo || o.location.z() > hi || nearest_depth(o) < 2.0) continue;
            slots.push_back({lane, s, l});
            Actor a{std::move(o), ActorKind::vehicle, detail::body_colour(rng), lighting != Lighting::day};
            sc.actors.push_back(std::move(a));
            ++placed;
        }
    };
    const auto count = [&](const Range& c) { return static_cast<int>(c.lo + rng.below(int(c.hi - c.lo) + 1)); };
    draw_vehicles(count(cfg.near_vehicles), cfg.distance.lo, cfg.near_range);
    draw_vehicles(count(cfg.far_vehicles), cfg.near_range, cfg.distance.hi);

    // Landmarks on both verges: street-light poles and sign boards every 25-60 m.
    for (int side : {-1, 1}) {
        for (double s = rng.uniform(6, 30); s < cfg.map_range + 40; s += rng.uniform(25, 60)) {
            const bool pole = rng.bernoulli(0.6);
            const double u = side * (r.half_width() + rng.uniform(1.0, 3.0));
            const double h = pole ? rng.uniform(5, 8) : rng.uniform(1.8, 2.6);
            const double w = pole ? 0.25 : rng.uniform(0.7, 1.2);
            const double l = pole ? 0.25 : 0.12;
            // Sign boards face the traffic: their width runs across the road.
            Object3D o = detail::place(sc, pole ? "Pole" : "Sign", h, w, l, s, u, r.heading(s));
            if (nearest_depth(o) < 2.0) continue;
            const std::array<double, 3> colour = pole ? std::array<double, 3>{0.55, 0.56, 0.58}
                                                      : std::array<double, 3>{0.10, 0.35, 0.75};
            sc.actors.push_back({std::move(o), ActorKind::landmark, colour, false});
        }
    }
    return sc;
}

}  // namespace r4d::sim
