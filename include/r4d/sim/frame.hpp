#pragma once
// One frame of the synthetic world, everything that goes to disk for it: the image, the KITTI
// labels, the calibration and the sensor sidecars, plus the hidden camera pose (kept in memory
// for tests and studies only; it is never written).
#include <array>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "r4d/core/camera.hpp"
#include "r4d/core/object.hpp"
#include "r4d/core/random.hpp"
#include "r4d/sim/geometry.hpp"
#include "r4d/sim/render.hpp"
#include "r4d/sim/sensors.hpp"
#include "r4d/sim/world.hpp"

namespace r4d::sim {

// KITTI occlusion level from the visible share of an object's in-image silhouette.
inline int occlusion_level(double visible_fraction) {
    return visible_fraction >= 0.85 ? 0 : visible_fraction >= 0.40 ? 1 : 2;
}
// Objects below this visible share (or with less than one visible pixel) get no label: the image
// cannot show them.
inline constexpr double min_visible_fraction = 0.10;

struct SimFrame {
    std::string id;
    Lighting lighting = Lighting::day;
    Camera camera;                     // P2 as written to calib/
    CameraPose pose;                   // hidden from the model
    int width = 0, height = 0;
    std::vector<std::uint8_t> rgb;     // H x W x 3, 8-bit
    std::vector<Object3D> labels;      // label_2: Car, Van, Truck
    std::vector<Object3D> lidar;       // lidar/: detections within the LiDAR range
    std::vector<RadarReturn> radar;    // radar/
    std::vector<Object3D> map;         // map/: Pole and Sign landmarks, exact positions
    std::vector<std::uint16_t> depth;  // depth/: KITTI depth units (metres * 256), 0 = none
};

inline std::string frame_id(int index) {
    char buffer[16];
    std::snprintf(buffer, sizeof buffer, "%06d", index);
    return buffer;
}

// The labels a camera can give a rendered scene: vehicles to label_2, landmarks to the map, each
// with its clipped 2D box, truncation (share of the silhouette outside the image) and occlusion
// level (from the ID buffer). `actor` and `visible` say, per vehicle label, which scene actor it
// is and its visible share.
struct SceneLabels {
    std::vector<Object3D> vehicles, landmarks;
    std::vector<int> actor;
    std::vector<double> visible;
};

inline SceneLabels label_scene(const Scene& sc, const Rendering& r, double map_range) {
    SceneLabels out;
    const double min_samples = double(r.supersample * r.supersample);
    for (std::size_t i = 0; i < sc.actors.size(); ++i) {
        const Actor& a = sc.actors[i];
        const Visibility& v = r.visibility[i];
        if (double(v.visible) < min_samples || v.fraction() < min_visible_fraction) continue;
        if (a.kind == ActorKind::landmark && a.object.location.z() > map_range) continue;
        const Projection2D p = project_box(a.object, sc.camera, sc.width, sc.height);
        Object3D o = a.object;
        o.box = p.box.clipped(sc.width, sc.height);
        o.truncated = p.truncated;
        o.occluded = occlusion_level(v.fraction());
        if (a.kind == ActorKind::landmark) {
            out.landmarks.push_back(std::move(o));
            continue;
        }
        out.vehicles.push_back(std::move(o));
        out.actor.push_back(int(i));
        out.visible.push_back(v.fraction());
    }
    return out;
}

// Frame `index` of the world with seed `seed`: independent of every other frame.
inline SimFrame generate_frame(const WorldSettings& cfg, std::uint64_t seed, int index, Renderer& renderer) {
    Rng rng(seed ^ (0x9e3779b97f4a7c15ULL * std::uint64_t(index + 1)));
    Lighting lighting = cfg.lighting;
    if (lighting == Lighting::mixed) lighting = std::array{Lighting::day, Lighting::dawn_dusk, Lighting::night}[rng.below(3)];
    const Scene sc = generate_scene(cfg, lighting, rng);
    const Rendering r = renderer.render(sc, cfg.supersample, rng);
    SceneLabels labels = label_scene(sc, r, cfg.map_range);

    SimFrame f;
    f.id = frame_id(index);
    f.lighting = lighting;
    f.camera = sc.camera;
    f.pose = sc.pose;
    f.width = sc.width, f.height = sc.height;
    f.rgb = r.rgb;
    f.labels = std::move(labels.vehicles);
    f.map = std::move(labels.landmarks);
    const LidarScan scan = scan_lidar(sc, r, cfg.lidar_max_range, rng);
    f.depth = scan.depth;
    f.lidar = detect_lidar(f.labels, labels.actor, scan, cfg.lidar_range, rng);
    f.radar = detect_radar(f.labels, labels.visible, cfg.radar_range, rng);
    return f;
}

}  // namespace r4d::sim
