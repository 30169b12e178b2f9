#pragma once
// The ground-line study: evidence that references carry what the image alone lacks. A flat road
// seen by a pinhole camera at height H, pitched by theta, puts the ground contact of a point at
// depth z on row v = v_h + f H / z, with the horizon row v_h = cy - f tan(theta). Both v_h and H
// are hidden per frame. Two estimators predict a target's depth from the bottom row of its box:
//   prior:  v_h = cy and H = the world's mean camera height (what an image-only model can assume);
//   fitted: v_h and f H fitted by least squares to the frame's references (box bottom row and the
//           depth of the box corner it shows), with a weak prior on H; one reference fits v_h
//           only; none falls back to the prior.
#include "r4d/core/eigen.hpp"
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>
#include <span>
#include <vector>

#include "r4d/core/camera.hpp"
#include "r4d/core/object.hpp"
#include "r4d/io/kitti.hpp"
#include "r4d/sim/dataset.hpp"
#include "r4d/sim/geometry.hpp"

namespace r4d::sim {

struct GroundFrame {
    Camera camera;
    std::vector<Object3D> labels;      // targets are the labels beyond `target_min_depth`
    std::vector<Object3D> references;  // boxes with known depth (LiDAR detections)
};

struct GroundLine {
    double horizon = 0;  // v_h, pixels
    double scale = 0;    // f H, pixel metres
    double depth(double bottom_row) const {
        return std::clamp(scale / std::max(bottom_row - horizon, 0.25), 1.0, 1000.0);
    }
};

inline GroundLine prior_ground_line(const Camera& cam, double mean_height) { return {cam.cy(), cam.fy() * mean_height}; }

// A reference's box bottom is the image row of its lowest-projecting bottom corner: the ground
// line is fitted at that corner's depth. References whose bottom is cut by the image edge (box
// bottom above the projected corner) tell nothing and are skipped.
struct GroundContact {
    double row = 0, depth = 0;
};

inline std::optional<GroundContact> ground_contact(const Camera& cam, const Object3D& ref) {
    const auto corners = box_corners(ref);
    GroundContact c{-1e300, 0};
    for (int i = 0; i < 4; ++i) {
        if (corners[i].z() < 0.5) return std::nullopt;
        const double v = cam.project(corners[i]).y();
        if (v > c.row) c = {v, corners[i].z()};
    }
    if (ref.box.y2() < c.row - 2.0) return std::nullopt;
    return GroundContact{ref.box.y2(), c.depth};
}

inline GroundLine fit_ground_line(const Camera& cam, std::span<const Object3D> refs, double mean_height) {
    const GroundLine prior = prior_ground_line(cam, mean_height);
    std::vector<GroundContact> contacts;
    for (const Object3D& r : refs)
        if (auto c = ground_contact(cam, r)) contacts.push_back(*c);
    if (contacts.empty()) return prior;
    if (contacts.size() == 1) return {contacts[0].row - prior.scale / contacts[0].depth, prior.scale};
    // Unknowns (v_h, fH); rows v_i = v_h + fH / z_i (1 px noise), plus fH = f * mean_height with a
    // 15 % spread, which keeps two close references from producing a wild slope.
    Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
    Eigen::Vector2d b = Eigen::Vector2d::Zero();
    for (const GroundContact& c : contacts) {
        const Eigen::Vector2d row(1.0, 1.0 / c.depth);
        A += row * row.transpose();
        b += row * c.row;
    }
    const double w = 1.0 / std::pow(0.15 * prior.scale, 2);
    A(1, 1) += w;
    b(1) += w * prior.scale;
    const Eigen::Vector2d x = A.ldlt().solve(b);
    return {x(0), std::max(x(1), 0.3 * prior.scale)};
}

struct GroundStudy {
    int frames = 0, targets = 0;
    double references_per_frame = 0;
    double abs_rel_prior = 0, abs_rel_fitted = 0;  // mean |d - d*| / d* over the targets
};

inline GroundStudy study_ground_line(std::span<const GroundFrame> frames, double mean_height, double target_min_depth) {
    GroundStudy s;
    std::size_t refs = 0;
    for (const GroundFrame& f : frames) {
        const GroundLine prior = prior_ground_line(f.camera, mean_height);
        const GroundLine fitted = fit_ground_line(f.camera, f.references, mean_height);
        refs += f.references.size();
        for (const Object3D& t : f.labels) {
            if (t.distance() <= target_min_depth) continue;
            s.abs_rel_prior += std::abs(prior.depth(t.box.y2()) - t.distance()) / t.distance();
            s.abs_rel_fitted += std::abs(fitted.depth(t.box.y2()) - t.distance()) / t.distance();
            ++s.targets;
        }
    }
    s.frames = int(frames.size());
    s.references_per_frame = frames.empty() ? 0 : double(refs) / double(frames.size());
    if (s.targets > 0) s.abs_rel_prior /= s.targets, s.abs_rel_fitted /= s.targets;
    return s;
}

// The study on a written world: references = lidar/, targets = label_2 beyond the LiDAR range,
// mean camera height from world.json.
inline GroundStudy study_ground_line(const std::filesystem::path& root) {
    const WorldInfo w = read_world_json(root);
    std::vector<GroundFrame> frames;
    for (int i = 0; i < w.frames; ++i) {
        const std::string id = frame_id(i);
        frames.push_back({kitti::read_calib(root / "calib" / (id + ".txt")).p2,
                          kitti::read_labels(root / "label_2" / (id + ".txt")),
                          kitti::read_labels(root / "lidar" / (id + ".txt"))});
    }
    return study_ground_line(frames, w.settings.camera_height.mid(), w.settings.lidar_range);
}

}  // namespace r4d::sim
