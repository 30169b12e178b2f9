// The world's drives: written as a KITTI tracking root that reads back through the tracking
// reader; the ego poses from the oxts agree with where the scene puts the landmarks; traffic moves
// at road speeds, overtakes and falls back; the box-height rule carries a track's distance; the
// same seed gives the same files.
#include <doctest/doctest.h>

#include <r4d/data/sequence_frames.hpp>
#include <r4d/data/sequences.hpp>
#include <r4d/sim/dataset.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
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

TEST_CASE("a drive's frames: targets with tracks, each with its own LiDAR past; the size-ratio rule holds on it") {
    const fs::path root = temp_dir("frames");
    write_sequences(root, small(), SequenceSettings{20.0, 10}, 21, 3, 0);
    int with_past = 0, targets = 0;
    std::vector<double> rule_errors;
    for (const auto& s : data::read_sequences(root, "trainval")) {
        CHECK(s.rate == 10);
        CHECK(s.width == 320);
        const auto frames = data::sequence_frames(s, {});
        for (const Frame& f : frames) {
            for (const Target& t : f.targets) {
                ++targets;
                CHECK(t.track >= 0);
                CHECK(*t.distance >= 40);
                bool own = false;
                for (const Reference& r : f.references) {
                    if (!r.past || r.past->track != t.track) continue;
                    own = true;
                    CHECK(r.kind == reference_kind("past"));
                    CHECK(r.distance < small().lidar_range * 1.05);
                    CHECK(r.past->age > 0);
                    CHECK(r.past->ego_advance > 0);  // the ego drives forward
                    rule_errors.push_back(std::abs(r.distance * r.box.height() / t.box.height() / *t.distance - 1));
                }
                with_past += own;
            }
        }
        // Single-frame references only: no past.
        data::SequenceFrameOptions single;
        single.history.reset();
        for (const Frame& f : data::sequence_frames(s, single))
            for (const Reference& r : f.references) CHECK(!r.past);
    }
    MESSAGE(targets, " targets, ", with_past, " with their own LiDAR past");
    REQUIRE(with_past > 20);
    std::sort(rule_errors.begin(), rule_errors.end());
    MESSAGE("size-ratio rule from the past: median error ", rule_errors[rule_errors.size() / 2], ", 90th percentile ",
            rule_errors[rule_errors.size() * 9 / 10]);
    CHECK(rule_errors[rule_errors.size() / 2] < 0.03);
    fs::remove_all(root);
}

TEST_CASE("tracker imperfections: id switches, fragments and missed frames, seeded") {
    const fs::path root = temp_dir("tracker");
    write_sequences(root, small(), SequenceSettings{6.0, 10}, 3, 1, 0);
    const data::Sequence s = data::read_sequence(root, "0000");
    const auto ids = [](const data::Sequence& q) {
        std::set<int> out;
        long lines = 0;
        for (const auto& f : q.frames)
            for (const auto& t : f.labels) out.insert(t.track_id), ++lines;
        return std::pair(out, lines);
    };
    const auto [perfect, lines] = ids(s);
    CHECK(data::with_imperfections(s, {}).frames.size() == s.frames.size());
    const auto [fragmented, fragmented_lines] = ids(data::with_imperfections(s, {.fragment = 1.0, .seed = 4}));
    CHECK(fragmented.size() > perfect.size());  // a new id for every track lived two frames or more
    CHECK(fragmented_lines == lines);
    const auto [missed, missed_lines] = ids(data::with_imperfections(s, {.missed = 0.3, .seed = 4}));
    CHECK(double(missed_lines) == doctest::Approx(0.7 * double(lines)).epsilon(0.1));
    // A switch keeps the set of ids but changes which object carries one.
    const data::Sequence switched = data::with_imperfections(s, {.id_switch = 1.0, .seed = 4});
    CHECK(ids(switched).first == perfect);
    int changed = 0;
    for (std::size_t i = 0; i < s.frames.size(); ++i)
        for (std::size_t k = 0; k < s.frames[i].labels.size(); ++k)
            changed += s.frames[i].labels[k].track_id != switched.frames[i].labels[k].track_id;
    CHECK(changed > 0);
    CHECK(ids(data::with_imperfections(s, {.id_switch = 0.5, .seed = 4})) ==
          ids(data::with_imperfections(s, {.id_switch = 0.5, .seed = 4})));
    CHECK_THROWS_WITH_AS(data::with_imperfections(s, {.missed = 1.5}), doctest::Contains("shares must lie in [0, 1]"), r4d::Error);
    fs::remove_all(root);
}
