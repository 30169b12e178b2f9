#pragma once
// Drives of the synthetic world: the ego moving along a road, other vehicles with their own speeds
// (overtaking it, falling back, pulling away, oncoming), entering and leaving the view, and the
// camera's hidden pitch varying smoothly; each frame rendered and sensed as a single frame is
// (sim/frame.hpp), with every vehicle's track id.
//
// The road is a curve in a fixed plane, parametrised by arc length S: its horizontal curvature
// and vertical curvature vary smoothly (sums of sines within the single-frame world's bounds). At
// the ego's arc length S the frame's Road (sim/world.hpp) is that curve's expansion about S, so a
// frame is a scene like any single-frame one, and consecutive frames agree on where the road,
// the landmarks and the vehicles are. Vehicles keep their lane; all vehicles of a lane share its
// speed, each with a small surge of its own, so that none runs into another.
#include "r4d/core/eigen.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <string>
#include <vector>

#include "r4d/core/camera.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/object.hpp"
#include "r4d/core/random.hpp"
#include "r4d/io/kitti_tracking.hpp"
#include "r4d/sim/frame.hpp"
#include "r4d/sim/geometry.hpp"
#include "r4d/sim/render.hpp"
#include "r4d/sim/sensors.hpp"
#include "r4d/sim/world.hpp"

namespace r4d::sim {

struct SequenceSettings {
    double length = 20;  // seconds
    double rate = 10;    // frames per second (KITTI's camera: 10 Hz)

    int frames() const { return std::max(1, int(std::lround(length * rate))); }
    void validate() const {
        require(rate >= 1 && rate <= 100, "sim::SequenceSettings", "rate ", rate, " Hz outside 1..100");
        require(length > 0 && length * rate <= 10000, "sim::SequenceSettings", "length ", length, " s at ", rate,
                " Hz is not 1..10000 frames");
    }
};

// One vehicle of a drive. Its arc length along the road at time t is s0 + speed t + surge(t);
// oncoming vehicles have a negative speed.
struct Vehicle {
    int track_id = 0;
    int lane = 0;
    double u = 0;        // lateral offset from the centre line, metres
    double s0 = 0;       // arc length at t = 0
    double speed = 0;    // m/s along the road
    double surge = 0, surge_rate = 0, surge_phase = 0;  // metres, rad/s, rad
    const char* type = "Car";
    double h = 0, w = 0, l = 0;
    std::array<double, 3> colour{};
    double s(double t) const { return s0 + speed * t + surge * std::sin(surge_rate * t + surge_phase); }
};

struct Landmark {
    double s = 0, u = 0;
    bool pole = true;
    double h = 0, w = 0, l = 0;
};

// The road as a curve: curvature and vertical curvature by arc length, and the ego's lane.
struct RoadCurve {
    int lanes = 3, oncoming_lanes = 1, ego_lane = 1;
    double lane_width = 3.5;
    std::array<double, 3> k{}, kw{}, kp{};  // horizontal curvature: sum of k_i sin(kw_i S + kp_i)
    std::array<double, 2> v{}, vw{}, vp{};  // vertical curvature, likewise

    double curvature(double s) const { return sum(k, kw, kp, s, 0); }
    double curvature_rate(double s) const { return sum(k, kw, kp, s, 1); }
    double vertical(double s) const { return sum(v, vw, vp, s, 0); }
    double vertical_rate(double s) const { return sum(v, vw, vp, s, 1); }

    // The frame's Road at arc length s: the curve's expansion about s, the camera on its lane.
    Road at(double s) const {
        Road r;
        r.lanes = lanes, r.oncoming_lanes = oncoming_lanes, r.ego_lane = ego_lane, r.lane_width = lane_width;
        r.offset = -r.lane_center(ego_lane);
        r.k0 = curvature(s), r.k1 = curvature_rate(s);
        r.v0 = vertical(s), r.v1 = vertical_rate(s);
        return r;
    }

private:
    template <std::size_t N>
    static double sum(const std::array<double, N>& a, const std::array<double, N>& w, const std::array<double, N>& p,
                      double s, int derivative) {
        double out = 0;
        for (std::size_t i = 0; i < N; ++i)
            out += derivative == 0 ? a[i] * std::sin(w[i] * s + p[i]) : a[i] * w[i] * std::cos(w[i] * s + p[i]);
        return out;
    }
};

// The ego's path in the road's plane: heading and position by arc length, integrated once.
struct EgoPath {
    double step = 0.25;                      // metres of arc length between samples
    std::vector<double> yaw, east, north, grade, up;  // grade: rise per metre; up: elevation

    EgoPath(const RoadCurve& road, double yaw0, double length) {
        const std::size_t n = std::size_t(std::ceil(length / step)) + 2;
        yaw.resize(n), east.resize(n), north.resize(n), grade.resize(n), up.resize(n);
        yaw[0] = yaw0, east[0] = north[0] = grade[0] = up[0] = 0;
        for (std::size_t i = 1; i < n; ++i) {
            const double s = (double(i) - 0.5) * step;  // midpoint rule
            // Curving towards the camera's right (+x) turns clockwise: the yaw (counter-clockwise) falls.
            const double mid_yaw = yaw[i - 1] - 0.5 * road.curvature(s) * step;
            const double mid_grade = grade[i - 1] + 0.5 * road.vertical(s) * step;
            yaw[i] = yaw[i - 1] - road.curvature(s) * step;
            grade[i] = grade[i - 1] + road.vertical(s) * step;
            east[i] = east[i - 1] + std::cos(mid_yaw) * step;
            north[i] = north[i - 1] + std::sin(mid_yaw) * step;
            up[i] = up[i - 1] + mid_grade * step;
        }
    }
    // Linear interpolation of a sampled quantity at arc length s.
    double at(const std::vector<double>& q, double s) const {
        const double x = std::clamp(s / step, 0.0, double(q.size() - 1) - 1e-9);
        const std::size_t i = std::size_t(x);
        const double f = x - double(i);
        return (1 - f) * q[i] + f * q[i + 1];
    }
};

// A drive: its road, camera, traffic and landmarks, everything drawn from the sequence's seed.
struct Drive {
    SequenceSettings timing;
    Lighting lighting = Lighting::day;
    Camera camera;
    int width = 0, height = 0;
    double camera_height = 1.6;
    std::array<double, 4> pitch_wave{};  // amplitudes and rates of two sines, hidden from the model
    std::array<double, 2> pitch_phase{};
    RoadCurve road;
    double speed_limit = 25;             // m/s
    double ego_speed = 20;               // m/s, constant
    std::vector<Vehicle> vehicles;       // every vehicle of the drive, in order of appearance
    std::vector<Landmark> landmarks;
    double yaw0 = 0;                     // the ego's initial heading, radians ccw from east

    double time(int frame) const { return frame / timing.rate; }
    double ego_s(int frame) const { return ego_speed * time(frame); }
    double pitch(int frame) const {
        const double t = time(frame);
        return pitch_wave[0] * std::sin(pitch_wave[1] * t + pitch_phase[0]) +
               pitch_wave[2] * std::sin(pitch_wave[3] * t + pitch_phase[1]);
    }
};

namespace detail {

// How far behind and ahead of the ego the traffic is kept (vehicles beyond are not in any frame).
inline constexpr double traffic_behind = 120, traffic_ahead_margin = 40;

struct LaneTraffic {
    double speed = 0;   // m/s, signed
    double gap_lo = 0, gap_mean = 0;
};

inline Vehicle draw_vehicle(Rng& rng, int& next_id, int lane, double u_centre, double speed, double s_at_t0) {
    Vehicle v;
    v.track_id = next_id++;
    const double p = rng.uniform();
    const auto& prior = size_priors[p < 0.78 ? 0 : p < 0.92 ? 1 : 2];
    v.type = prior.type;
    v.h = clamp_normal(rng, prior.h, prior.sh);
    v.w = clamp_normal(rng, prior.w, prior.sw);
    v.l = clamp_normal(rng, prior.l, prior.sl);
    v.lane = lane;
    v.u = u_centre + rng.normal(0, 0.25);
    v.speed = speed;
    v.surge = rng.uniform(0, 1.5);
    v.surge_rate = 2 * std::numbers::pi / rng.uniform(6, 20);
    v.surge_phase = rng.uniform(0, 2 * std::numbers::pi);
    v.s0 = s_at_t0 - v.surge * std::sin(v.surge_phase);
    v.colour = body_colour(rng);
    return v;
}

}  // namespace detail

// Draws drive `index` of the world with seed `seed`.
inline Drive generate_drive(const WorldSettings& cfg, const SequenceSettings& timing, std::uint64_t seed, int index) {
    cfg.validate();
    timing.validate();
    Rng rng(seed ^ (0xd1b54a32d192ed03ULL * std::uint64_t(index + 1)) ^ 0x5e9ULL);
    Drive d;
    d.timing = timing;
    d.lighting = cfg.lighting;
    if (d.lighting == Lighting::mixed) d.lighting = std::array{Lighting::day, Lighting::dawn_dusk, Lighting::night}[rng.below(3)];
    d.width = cfg.width, d.height = cfg.height;
    const double f = cfg.focal_scale.sample(rng) * cfg.width;
    const double cx = 0.5 * cfg.width + rng.uniform(-0.01, 0.01) * cfg.width;
    const double cy = 0.47 * cfg.height + rng.uniform(-0.01, 0.01) * cfg.height;
    d.camera = Camera::pinhole(f, f, cx, cy);
    d.camera_height = cfg.camera_height.sample(rng);
    // Pitch: a slow sway (road and load) and a faster body pitch, within +-max_pitch together.
    const double max_pitch = cfg.max_pitch_deg * std::numbers::pi / 180;
    const double slow = rng.uniform(0.5, 0.8);
    d.pitch_wave = {slow * max_pitch, 2 * std::numbers::pi / rng.uniform(5, 15), (1 - slow) * max_pitch,
                    2 * std::numbers::pi / rng.uniform(0.8, 2.5)};
    d.pitch_phase = {rng.uniform(0, 2 * std::numbers::pi), rng.uniform(0, 2 * std::numbers::pi)};

    RoadCurve& r = d.road;
    r.lanes = rng.bernoulli(0.5) ? 3 : 4;
    r.oncoming_lanes = r.lanes / 2;
    r.ego_lane = r.oncoming_lanes + static_cast<int>(rng.below(r.lanes - r.oncoming_lanes));
    // Curvature within the single-frame world's 1/1500 per metre, varying over 300-2000 m.
    for (std::size_t i = 0; i < 3; ++i) {
        r.k[i] = rng.uniform(-1, 1) / 4500;
        r.kw[i] = 2 * std::numbers::pi / rng.uniform(300, 2000);
        r.kp[i] = rng.uniform(0, 2 * std::numbers::pi);
    }
    for (std::size_t i = 0; i < 2; ++i) {
        r.v[i] = rng.uniform(-1, 1) * 1e-5;
        r.vw[i] = 2 * std::numbers::pi / rng.uniform(200, 1000);
        r.vp[i] = rng.uniform(0, 2 * std::numbers::pi);
    }
    d.yaw0 = rng.uniform(-std::numbers::pi, std::numbers::pi);

    // Traffic: a rural highway's limit; the left lanes of the ego's side the faster ones.
    d.speed_limit = std::array{70.0, 90.0, 110.0}[rng.below(3)] / 3.6;
    const Road road0 = r.at(0);
    std::vector<detail::LaneTraffic> lanes(std::size_t(r.lanes));
    for (int lane = 0; lane < r.lanes; ++lane) {
        auto& t = lanes[std::size_t(lane)];
        const bool oncoming = lane < r.oncoming_lanes;
        const int rank = oncoming ? r.oncoming_lanes - 1 - lane : lane - r.oncoming_lanes;  // 0: next to the centre
        t.speed = d.speed_limit * (1.08 - 0.12 * rank + rng.normal(0, 0.04)) * (oncoming ? -1 : 1);
        t.gap_lo = rng.uniform(15, 30);
        t.gap_mean = rng.uniform(20, 90);
    }
    d.ego_speed = std::abs(lanes[std::size_t(r.ego_lane)].speed) * rng.uniform(0.8, 0.97);

    // Each lane's vehicles over the whole drive: a platoon at the lane's speed, laid out at t = 0
    // over every arc length the drive's frames can see (ahead of the ego, and behind it for the
    // lanes that overtake it).
    const double duration = timing.frames() / timing.rate;
    const double ahead = cfg.distance.hi + detail::traffic_ahead_margin;
    int next_id = 0;
    for (int lane = 0; lane < r.lanes; ++lane) {
        const auto& t = lanes[std::size_t(lane)];
        const double relative = t.speed - d.ego_speed;
        // The stretch of road (arc length at t = 0) whose vehicles come within [-behind, ahead] of the ego.
        double lo = -detail::traffic_behind, hi = ahead;
        if (relative < 0) hi -= relative * duration;  // slower lanes: the ego reaches vehicles far ahead
        else lo -= relative * duration;               // faster lanes: vehicles from far behind catch up
        if (lane == r.ego_lane) lo = 15;             // none behind the ego in its own lane, none on it
        for (double s = lo + rng.uniform(0, t.gap_mean); s < hi;) {
            Vehicle v = detail::draw_vehicle(rng, next_id, lane, road0.lane_center(lane), t.speed, s);
            const double extent = v.l + 2 * v.surge;
            d.vehicles.push_back(v);
            s += extent + t.gap_lo + rng.uniform(0, 2 * t.gap_mean);
        }
    }
    // Landmarks on both verges: street-light poles and sign boards every 25-60 m.
    for (int side : {-1, 1}) {
        for (double s = rng.uniform(6, 30); s < d.ego_speed * duration + cfg.map_range + 40; s += rng.uniform(25, 60)) {
            Landmark m;
            m.pole = rng.bernoulli(0.6);
            m.s = s;
            m.u = side * (0.5 * r.lanes * r.lane_width + rng.uniform(1.0, 3.0));
            m.h = m.pole ? rng.uniform(5, 8) : rng.uniform(1.8, 2.6);
            m.w = m.pole ? 0.25 : rng.uniform(0.7, 1.2);
            m.l = m.pole ? 0.25 : 0.12;
            d.landmarks.push_back(m);
        }
    }
    return d;
}

// The scene of frame `frame` of a drive, and the track id of each of its vehicle actors.
struct DriveScene {
    Scene scene;
    std::vector<int> track_ids;  // per vehicle actor (actors[i] for i < track_ids.size())
};

inline DriveScene drive_scene(const WorldSettings& cfg, const Drive& d, int frame) {
    DriveScene out;
    Scene& sc = out.scene;
    sc.lighting = d.lighting;
    sc.width = d.width, sc.height = d.height;
    sc.camera = d.camera;
    sc.pose.height = d.camera_height;
    sc.pose.pitch = d.pitch(frame);
    const double t = d.time(frame), ego = d.ego_s(frame);
    sc.road = d.road.at(ego);
    const Road& r = sc.road;
    for (const Vehicle& v : d.vehicles) {
        const double s = v.s(t) - ego;
        if (s < -10 || s > cfg.distance.hi + 10) continue;
        const bool oncoming = v.lane < r.oncoming_lanes;
        const double heading = r.heading(s) + (oncoming ? std::numbers::pi : 0);
        Object3D o = detail::place(sc, v.type, v.h, v.w, v.l, s, v.u, heading);
        if (o.location.z() < cfg.distance.lo || o.location.z() > cfg.distance.hi || nearest_depth(o) < 2.0) continue;
        sc.actors.push_back({std::move(o), ActorKind::vehicle, v.colour, d.lighting != Lighting::day});
        out.track_ids.push_back(v.track_id);
    }
    for (const Landmark& m : d.landmarks) {
        const double s = m.s - ego;
        if (s < 2 || s > cfg.map_range + 40) continue;
        Object3D o = detail::place(sc, m.pole ? "Pole" : "Sign", m.h, m.w, m.l, s, m.u, r.heading(s));
        if (nearest_depth(o) < 2.0) continue;
        const std::array<double, 3> colour = m.pole ? std::array<double, 3>{0.55, 0.56, 0.58}
                                                    : std::array<double, 3>{0.10, 0.35, 0.75};
        sc.actors.push_back({std::move(o), ActorKind::landmark, colour, false});
    }
    return out;
}

// The ego's GPS/IMU record at a frame (the IMU at the camera, its axes the road's: the hidden
// camera pitch is not in it). Positions are in a local east-north plane about (lat0, lon0).
inline kitti::Oxts drive_oxts(const Drive& d, const EgoPath& path, int frame) {
    constexpr double lat0 = 49.0, lon0 = 8.4;  // near Karlsruhe, where KITTI drove
    const double scale = std::cos(lat0 * std::numbers::pi / 180);
    const double s = d.ego_s(frame);
    const Eigen::Vector2d origin = kitti::mercator(lat0, lon0, scale);
    // The ego drives its lane's centre: the centre line's point, moved to the right by the lane's offset.
    const double yaw = path.at(path.yaw, s), u = d.road.at(0).lane_center(d.road.ego_lane);
    const Eigen::Vector2d at(path.at(path.east, s) + u * std::sin(yaw), path.at(path.north, s) - u * std::cos(yaw));
    const auto [lat, lon] = kitti::inverse_mercator(origin + at, scale);
    kitti::Oxts o;
    o.lat = lat, o.lon = lon;
    o.alt = 110 + path.at(path.up, s) + d.camera_height;
    o.yaw = yaw;
    o.pitch = -std::atan(path.at(path.grade, s));  // positive: front down
    o.vf = d.ego_speed;
    o.ve = d.ego_speed * std::cos(o.yaw), o.vn = d.ego_speed * std::sin(o.yaw);
    o.vu = d.ego_speed * path.at(path.grade, s);
    o.az = o.au = 9.81;
    o.wz = o.wu = -d.ego_speed * d.road.curvature(s);
    o.pos_accuracy = 0.02, o.vel_accuracy = 0.02;
    o.navstat = 4, o.numsats = 10, o.posmode = 4, o.velmode = 4, o.orimode = 0;
    return o;
}

// Everything a frame of a drive writes: the single-frame content, the labels and LiDAR
// detections with their track ids, and the ego's oxts record.
struct SequenceFrame {
    SimFrame frame;                                 // labels, LiDAR, radar, map, depth, image
    std::vector<kitti::TrackedObject> labels;       // label_02 lines of this frame
    std::vector<kitti::TrackedObject> lidar;        // LiDAR detections, associated to tracks
    kitti::Oxts oxts;
};

inline SequenceFrame generate_sequence_frame(const WorldSettings& cfg, const Drive& d, const EgoPath& path,
                                             std::uint64_t seed, int sequence, int index, Renderer& renderer) {
    Rng rng(seed ^ (0x9e3779b97f4a7c15ULL * std::uint64_t(index + 1)) ^ (0xbf58476d1ce4e5b9ULL * std::uint64_t(sequence + 1)));
    const DriveScene ds = drive_scene(cfg, d, index);
    const Scene& sc = ds.scene;
    const Rendering r = renderer.render(sc, cfg.supersample, rng);
    SceneLabels labels = label_scene(sc, r, cfg.map_range);

    SequenceFrame out;
    SimFrame& f = out.frame;
    f.id = frame_id(index);
    f.lighting = d.lighting;
    f.camera = sc.camera;
    f.pose = sc.pose;
    f.width = sc.width, f.height = sc.height;
    f.rgb = r.rgb;
    f.map = std::move(labels.landmarks);
    const LidarScan scan = scan_lidar(sc, r, cfg.lidar_max_range, rng);
    f.depth = scan.depth;
    std::vector<std::size_t> detected;
    f.lidar = detect_lidar(labels.vehicles, labels.actor, scan, cfg.lidar_range, rng, &detected);
    f.radar = detect_radar(labels.vehicles, labels.visible, cfg.radar_range, rng);
    f.labels = labels.vehicles;
    const auto tracked = [&](const Object3D& o, std::size_t label) {
        kitti::TrackedObject t{index, ds.track_ids[std::size_t(labels.actor[label])], o};
        t.object.truncated = kitti::truncation_level(o.truncated);
        return t;
    };
    for (std::size_t i = 0; i < f.labels.size(); ++i) out.labels.push_back(tracked(f.labels[i], i));
    for (std::size_t i = 0; i < f.lidar.size(); ++i) out.lidar.push_back(tracked(f.lidar[i], detected[i]));
    out.oxts = drive_oxts(d, path, index);
    return out;
}

}  // namespace r4d::sim
