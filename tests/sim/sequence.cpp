// The world's drives: written as a KITTI tracking root that reads back through the tracking
// reader; the ego poses from the oxts agree with where the scene puts the landmarks; traffic moves
// at road speeds, overtakes and falls back; the box-height rule carries a track's distance; the
// same seed gives the same files.
#include <doctest/doctest.h>

#include <r4d/data/sequences.hpp>
#include <r4d/sim/dataset.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <string>
#include <vector>

using namespace r4d;
using namespace r4d::sim;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir(const std::string& name) {
    const fs::path p = fs::temp_directory_path() / ("r4d_test_sim_seq_" + name);
    fs::remove_all(p);
    return p;
}

std::string slurp(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
}

WorldSettings small() {
    WorldSettings cfg;
    cfg.width = 320, cfg.height = 96;
    cfg.supersample = 1;
    return cfg;
}

}  // namespace

TEST_CASE("drives write a tracking root that reads back frame by frame, the same for the same seed") {
    const fs::path a = temp_dir("a"), b = temp_dir("b");
    const SequenceSettings timing{3.0, 10};
    const SequenceStatistics stats = write_sequences(a, small(), timing, 5, 3, 0.34);
    write_sequences(b, small(), timing, 5, 3, 0.34);
    for (const char* file : {"label_02/0001.txt", "oxts/0001.txt", "lidar/0002.txt", "calib/0000.txt", "world.json",
                             "image_02/0002/000029.png", "radar/0000/000004.txt", "map/0001/000010.txt"})
        CHECK_MESSAGE(slurp(a / file) == slurp(b / file), file);
    CHECK(!slurp(a / "image_02/0002/000029.png").empty());

    const auto sequences = data::read_sequences(a, "trainval");
    REQUIRE(sequences.size() == 3);
    CHECK(data::read_sequences(a, "val").size() == 1);
    long labels = 0;
    for (const data::Sequence& s : sequences) {
        REQUIRE(s.frames.size() == 30);
        CHECK(s.has_poses);
        CHECK(s.calibration.p2.fx() > 100);
        for (const auto& f : s.frames) {
            labels += long(f.labels.size());
            CHECK(f.image.has_value());
            for (const auto& d : f.lidar) {  // every detection belongs to a labelled track of its frame
                CHECK(d.object.distance() < small().lidar_range * 1.05);
                CHECK(std::any_of(f.labels.begin(), f.labels.end(), [&](const auto& t) { return t.track_id == d.track_id; }));
            }
        }
    }
    CHECK(labels == stats.labels);
    CHECK(stats.frames == 90);
    const auto world = nlohmann::json::parse(slurp(a / "world.json"));
    CHECK(world.at("format") == "kitti_tracking");
    CHECK(world.at("statistics").at("far_labels") == stats.far_labels);
    CHECK(read_world_json(a).frames == 90);
    for (const auto& p : {a, b}) fs::remove_all(p);
}

TEST_CASE("the oxts poses carry the landmarks of one frame onto the same landmarks of a later frame") {
    WorldSettings cfg = small();
    cfg.max_pitch_deg = 0;  // the hidden pitch is not in the poses: leave it out to test the poses alone
    const SequenceSettings timing{4.0, 10};
    const fs::path root = temp_dir("poses");
    write_sequences(root, cfg, timing, 11, 2, 0);
    int matched = 0;
    for (int index : {0, 1}) {
        const data::Sequence s = data::read_sequence(root, sequence_id(index));  // the poses, from the files
        const Drive d = generate_drive(cfg, timing, 11, index);                  // every landmark, seen or not
        const auto landmarks = [&](int frame) {
            std::vector<Object3D> out;
            for (const Actor& a : drive_scene(cfg, d, frame).scene.actors)
                if (a.kind == ActorKind::landmark) out.push_back(a.object);
            return out;
        };
        const int later = 25;
        const auto before = landmarks(0), after = landmarks(later);
        // A landmark at `later`, carried to frame 0, lands on one of frame 0.
        for (const Object3D& m : after) {
            const Eigen::Vector3d p = s.frames[std::size_t(later)].pose * m.location;
            if (p.z() > 150 || p.z() < 5) continue;
            double nearest = 1e9;
            for (const Object3D& o : before)
                if (o.type == m.type) nearest = std::min(nearest, (o.location - p).norm());
            CHECK_MESSAGE(nearest < 0.3, index, ": landmark at ", m.location.z(), " m moved to ", p.z(), " m");
            ++matched;
        }
    }
    CHECK(matched >= 5);
    fs::remove_all(root);
}

TEST_CASE("traffic: road speeds, vehicles overtaking and falling back, the box-height rule along a track") {
    const WorldSettings cfg = small();
    const SequenceSettings timing{12.0, 10};
    int overtaking = 0, falling_back = 0, oncoming = 0, pairs = 0;
    std::vector<double> rule_errors;
    for (int index = 0; index < 6; ++index) {
        const Drive d = generate_drive(cfg, timing, 77, index);
        CHECK(d.ego_speed > 50 / 3.6);
        CHECK(d.ego_speed < 130 / 3.6);
        for (const Vehicle& v : d.vehicles) {
            CHECK(std::abs(v.speed) > 45 / 3.6);
            CHECK(std::abs(v.speed) < 140 / 3.6);
            oncoming += v.speed < 0;
        }
        // Follow each vehicle through the scenes: its depth now and 2 s later, and its box heights.
        std::map<int, std::vector<std::pair<double, double>>> track;  // id -> (depth, box height) per frame
        Renderer renderer;
        for (int frame = 0; frame < timing.frames(); frame += 5) {
            const DriveScene ds = drive_scene(cfg, d, frame);
            for (std::size_t i = 0; i < ds.track_ids.size(); ++i) {
                const Object3D& o = ds.scene.actors[i].object;
                const Projection2D p = project_box(o, ds.scene.camera, ds.scene.width, ds.scene.height);
                if (p.truncated > 0) continue;
                track[ds.track_ids[i]].push_back({o.location.z(), p.box.height()});
            }
        }
        for (const auto& [id, seen] : track) {
            if (seen.size() < 2) continue;
            const double first = seen.front().first, last = seen.back().first;
            overtaking += first < cfg.lidar_range && last > cfg.lidar_range + 10;
            falling_back += first > cfg.lidar_range + 10 && last < cfg.lidar_range;
            // d_now ~ d_past h_past / h_now for a far, rigid box.
            for (std::size_t k = 1; k < seen.size(); ++k)
                if (seen[k - 1].first > 40 && seen[k].first > 40) {
                    const double rule = seen[k - 1].first * seen[k - 1].second / seen[k].second;
                    rule_errors.push_back(std::abs(rule / seen[k].first - 1));
                    ++pairs;
                }
        }
    }
    MESSAGE("overtaking ", overtaking, ", falling back ", falling_back, ", oncoming vehicles ", oncoming,
            ", rule pairs ", pairs);
    CHECK(overtaking > 0);
    CHECK(falling_back > 0);
    CHECK(oncoming > 0);
    REQUIRE(pairs > 50);
    std::nth_element(rule_errors.begin(), rule_errors.begin() + long(rule_errors.size() / 2), rule_errors.end());
    CHECK(rule_errors[rule_errors.size() / 2] < 0.02);
}
