#include <doctest/doctest.h>

#include <r4d/io/kitti.hpp>
#include <r4d/sim/dataset.hpp>
#include <r4d/sim/ground.hpp>

#include <array>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <string>

using namespace r4d;
using namespace r4d::sim;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir(const std::string& name) {
    const fs::path p = fs::temp_directory_path() / ("r4d_test_sim_" + name);
    fs::remove_all(p);
    return p;
}

std::map<std::string, std::string> read_tree(const fs::path& root) {
    std::map<std::string, std::string> files;
    for (const auto& e : fs::recursive_directory_iterator(root))
        if (e.is_regular_file()) {
            std::ifstream in(e.path(), std::ios::binary);
            files[fs::relative(e.path(), root).string()] = {std::istreambuf_iterator<char>(in), {}};
        }
    return files;
}

WorldSettings small() {
    WorldSettings cfg;
    cfg.width = 320, cfg.height = 96;
    return cfg;
}

}  // namespace

TEST_CASE("the same seed gives byte-identical files; another seed does not") {
    const fs::path a = temp_dir("a"), b = temp_dir("b"), c = temp_dir("c");
    write_dataset(a, small(), 42, 4, 0.25);
    write_dataset(b, small(), 42, 4, 0.25);
    write_dataset(c, small(), 43, 4, 0.25);
    const auto ta = read_tree(a), tb = read_tree(b), tc = read_tree(c);
    CHECK(ta.size() == 4 * 7 + 5);  // 7 files per frame, 3 image sets, world.json, the writer lock
    CHECK(ta == tb);
    CHECK(ta.at("image_2/000000.png") != tc.at("image_2/000000.png"));
    CHECK(ta.at("world.json") != tc.at("world.json"));
    for (const auto& p : {a, b, c}) fs::remove_all(p);
}

TEST_CASE("the written world reads back unchanged through r4d's KITTI reader and the sidecar readers") {
    const fs::path root = temp_dir("roundtrip");
    const WorldSettings cfg = small();
    write_dataset(root, cfg, 9, 5, 0.4);
    const kitti::Dataset train(root, "train"), val(root, "val");
    CHECK(train.size() == 3);
    CHECK(val.size() == 2);
    Renderer renderer;
    for (int i = 0; i < 5; ++i) {
        const SimFrame f = generate_frame(cfg, 9, i, renderer);
        const std::string id = frame_id(i);
        const auto labels = kitti::read_labels(root / "label_2" / (id + ".txt"));
        REQUIRE(labels.size() == f.labels.size());
        for (std::size_t k = 0; k < labels.size(); ++k) {
            CHECK(labels[k].type == f.labels[k].type);
            CHECK(labels[k].box == f.labels[k].box);
            CHECK(labels[k].location == f.labels[k].location);
            CHECK(labels[k].rotation_y == f.labels[k].rotation_y);
            CHECK(labels[k].occluded == f.labels[k].occluded);
        }
        CHECK(kitti::read_calib(root / "calib" / (id + ".txt")).p2.P() == f.camera.P());
        const Image image = io::read_png(root / "image_2" / (id + ".png"));
        CHECK(image.shape()[0] == 96);
        CHECK(image.shape()[1] == 320);
        CHECK(std::lround(image(10, 20, 1) * 255) == f.rgb[(10 * 320 + 20) * 3 + 1]);
        const Sidecars s = read_sidecars(root, id);
        CHECK(s.lidar.size() == f.lidar.size());
        for (std::size_t k = 0; k < s.lidar.size(); ++k) CHECK(s.lidar[k].location == f.lidar[k].location);
        CHECK(s.map.size() == f.map.size());
        REQUIRE(s.radar.size() == f.radar.size());
        for (std::size_t k = 0; k < s.radar.size(); ++k) {
            CHECK(s.radar[k].range == f.radar[k].range);
            CHECK(s.radar[k].azimuth == f.radar[k].azimuth);
            CHECK(s.radar[k].box == f.radar[k].box);
        }
        CHECK(s.depth.width == 320);
        CHECK(s.depth.values == f.depth);
    }
    const WorldInfo w = read_world_json(root);
    CHECK(w.seed == 9);
    CHECK(w.frames == 5);
    CHECK(w.val_fraction == 0.4);
    CHECK(w.settings.width == 320);
    CHECK(to_json(w.settings) == to_json(cfg));
    CHECK_THROWS_WITH_AS(parse_radar("1 2 3\n", "radar/x.txt"), doctest::Contains("radar/x.txt:1"), r4d::Error);
    fs::remove_all(root);
}

TEST_CASE("statistics of a generated set: distances, references per frame, long-range targets, lighting") {
    WorldSettings cfg = small();
    Renderer renderer;
    constexpr int frames = 200;
    std::array<int, 5> histogram{};  // 50 m bins over the vehicles' depths
    int labels = 0, beyond = 0, frames_with_far = 0, lidar = 0, radar = 0, radar_far = 0;
    std::map<Lighting, int> lighting;
    std::vector<GroundFrame> study;
    for (int i = 0; i < frames; ++i) {
        const SimFrame f = generate_frame(cfg, 2024, i, renderer);
        ++lighting[f.lighting];
        bool far = false;
        for (const Object3D& o : f.labels) {
            REQUIRE(o.distance() >= 5);
            REQUIRE(o.distance() <= 250);
            ++histogram[std::min(4, int(o.distance() / 50))];
            ++labels;
            if (o.distance() > cfg.lidar_range) ++beyond, far = true;
        }
        frames_with_far += far;
        for (const Object3D& o : f.lidar) CHECK(o.distance() <= cfg.lidar_range * 1.05);
        lidar += int(f.lidar.size());
        for (const RadarReturn& r : f.radar) {
            CHECK(r.range <= cfg.radar_range + 1);
            radar_far += r.range > cfg.lidar_range;
        }
        radar += int(f.radar.size());
        study.push_back({f.camera, f.labels, f.lidar});
    }
    const double refs_per_frame = double(lidar) / frames;
    MESSAGE("labels/frame ", double(labels) / frames, ", LiDAR references/frame ", refs_per_frame,
            ", radar returns/frame ", double(radar) / frames, ", share of labels beyond the LiDAR range ",
            double(beyond) / labels);
    MESSAGE("depth histogram (50 m bins): ", histogram[0], " ", histogram[1], " ", histogram[2], " ", histogram[3], " ",
            histogram[4]);
    CHECK(refs_per_frame > 3.0);
    CHECK(refs_per_frame < 5.5);
    MESSAGE("share of frames with targets beyond the LiDAR range ", double(frames_with_far) / frames);
    CHECK(double(frames_with_far) / frames > 0.8);
    CHECK(double(beyond) / labels > 0.4);
    for (int n : histogram) CHECK(n > labels / 20);  // every distance band from 0 to 250 m is populated
    CHECK(radar_far > radar / 3);                    // radar reaches beyond the LiDAR
    for (Lighting l : {Lighting::day, Lighting::dawn_dusk, Lighting::night}) CHECK(lighting[l] > frames / 5);

    // References carry what the image lacks: fitting the ground line to them beats the mean pose.
    const GroundStudy s = study_ground_line(study, cfg.camera_height.mid(), cfg.lidar_range);
    MESSAGE("ground-line study: ", s.targets, " targets, Abs Rel with the mean pitch and height ", s.abs_rel_prior,
            ", with the ground line fitted to the references ", s.abs_rel_fitted);
    CHECK(s.targets > 500);
    CHECK(s.abs_rel_fitted < 0.4);
    CHECK(s.abs_rel_prior > 2.5 * s.abs_rel_fitted);
}
