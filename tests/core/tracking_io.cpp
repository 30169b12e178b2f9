// KITTI tracking format: label_02 lines (frame, track id, the label_2 fields), oxts records and the
// devkit's poses, tracking-style calib keys, and a tracking root read into sequences. The files
// here are written by hand after the devkit_tracking readme's field list.
#include <doctest/doctest.h>

#include <r4d/data/sequences.hpp>
#include <r4d/io/kitti_tracking.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>

#include "core/temp_dir.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace r4d;

namespace {

// Lines as KITTI's training/label_02/0000.txt has them: six decimals, truncation a level,
// DontCare with the track id -1 and its placeholders.
const std::string tracking_text =
    "0 -1 DontCare -1 -1 -10.000000 219.310000 188.490000 245.500000 218.560000 -1000.000000 -1000.000000 "
    "-1000.000000 -10.000000 -1.000000 -1.000000 -1.000000\n"
    "0 0 Van 0 0 -1.793451 296.744956 161.752147 455.226042 292.372804 2.000000 1.823255 4.433886 -4.552284 "
    "1.858523 13.410495 -2.115488\n"
    "1 0 Van 0 0 -1.796862 294.898777 156.024256 452.199718 284.621269 2.000000 1.823255 4.433886 -4.650437 "
    "1.766563 13.581093 -2.121519\n"
    "1 2 Car 1 1 -1.424334 0.000000 185.402713 86.290113 232.011237 1.594000 1.621000 4.130000 -18.126924 "
    "1.844003 23.571331 -2.081916\n";

// An oxts line of KITTI's raw format (30 values, the last five integers).
const std::string oxts_line =
    "49.011212804408 8.4228850417969 112.83492279053 0.022447 1e-05 -1.2219096732051 -3.3256321640686 "
    "1.1384311814592 3.5147680214713 0.037625160413037 -0.03878884255623 -0.29437452763793 0.037166856911681 "
    "9.9957015129717 -0.30581030960531 -0.19635662515203 9.9942128010936 -0.017332142869546 0.024792163815438 "
    "0.14511808479348 -0.017498934149631 0.021393359392165 0.14563031426063 0.49229361157748 0.068883960397178 "
    "4 10 4 4 0";

using test::error_of;

std::string tracking_error(const std::string& text) {
    return error_of([&] { kitti::parse_tracking_labels(text, "label_02/0003.txt"); });
}

void spit(const fs::path& path, const std::string& text) {
    fs::create_directories(path.parent_path());
    std::ofstream(path, std::ios::binary) << text;
}

// An oxts record at (east, north) metres from a point at latitude 49, heading `yaw`.
kitti::Oxts oxts_at(double east, double north, double yaw) {
    const double scale = std::cos(49.0 * std::numbers::pi / 180);
    const auto [lat, lon] = kitti::inverse_mercator(kitti::mercator(49.0, 8.4, scale) + Eigen::Vector2d(east, north), scale);
    kitti::Oxts o;
    o.lat = lat, o.lon = lon, o.alt = 100, o.yaw = yaw;
    return o;
}

}  // namespace

TEST_CASE("label_02 lines read field by field and write back byte for byte") {
    const auto objects = kitti::parse_tracking_labels(tracking_text, "label_02/0000.txt");
    REQUIRE(objects.size() == 4);
    CHECK(objects[0].frame == 0);
    CHECK(objects[0].track_id == -1);
    CHECK(objects[0].object.is_dont_care());
    const auto& van = objects[2];
    CHECK(van.frame == 1);
    CHECK(van.track_id == 0);
    CHECK(van.object.type == "Van");
    CHECK(van.object.box.x1() == doctest::Approx(294.898777));
    CHECK(van.object.height == doctest::Approx(2.0));
    CHECK(van.object.location.z() == doctest::Approx(13.581093));
    CHECK(van.object.rotation_y == doctest::Approx(-2.121519));
    CHECK(objects[3].object.truncated == 1);  // a level, not a share
    CHECK(objects[3].object.occluded == 1);
    CHECK(kitti::format_tracking_labels(objects) == tracking_text);
}

TEST_CASE("bad label_02 files are refused with the file, line and field") {
    const std::string car = "4 7 Car 0 0 -1.42 10.0 185.4 86.2 232.0 1.59 1.62 4.13 -18.12 1.84 23.57 -2.08";
    CHECK(tracking_error(car).empty());
    CHECK(tracking_error(car + " 0.9 1") == "label_02/0003.txt:1: expected 17 fields (18 with score), got 19: '" + car + " 0.9 1'");
    CHECK(tracking_error("x" + car) == "label_02/0003.txt:1: field 1 'frame': not an integer: 'x4'");
    CHECK(tracking_error("-4" + car.substr(1)) == "label_02/0003.txt:1: field 1 'frame': -4 outside 0..1000000");
    CHECK(tracking_error("4 -1" + car.substr(3)) == "label_02/0003.txt:1: field 2 'track_id': -1 outside 0..1000000");
    CHECK(tracking_error("4 7 truck" + car.substr(7)).find("field 3 'type': unknown class 'truck'") != std::string::npos);
    CHECK(tracking_error("4 7 Car 0.5" + car.substr(9)) ==
          "label_02/0003.txt:1: field 4 'truncated': truncation must be the level 0, 1 or 2, got 0.5");
    CHECK(tracking_error(car.substr(0, car.find(" 23.57")) + " nan -2.08") ==
          "label_02/0003.txt:1: field 16 'z': not a finite number: 'nan'");
    CHECK(tracking_error("4 3 DontCare -1 -1 -10 1 2 3 4 -1000 -1000 -1000 -10 -1 -1 -1").find(
              "field 2 'track_id': a DontCare region has the track id -1, got 3") != std::string::npos);
    CHECK(tracking_error(car + "\n5 7 Car 0 0 0 1 1 2 2 1.5 1.6 4 1 1.5 30 0\n" + car) ==
          "label_02/0003.txt:3: track 7 appears twice in frame 4 (also line 1)");
    CHECK(tracking_error(car + "\n\n" + car).find("label_02/0003.txt:2: empty line") != std::string::npos);
}

TEST_CASE("oxts records read all 30 values and write back losslessly") {
    const auto records = kitti::parse_oxts(oxts_line + "\n", "oxts/0000.txt");
    REQUIRE(records.size() == 1);
    const kitti::Oxts& o = records[0];
    CHECK(o.lat == 49.011212804408);
    CHECK(o.yaw == -1.2219096732051);
    CHECK(o.vf == 3.5147680214713);
    CHECK(o.vel_accuracy == 0.068883960397178);
    CHECK(o.navstat == 4);
    CHECK(o.numsats == 10);
    CHECK(o.orimode == 0);
    const auto again = kitti::parse_oxts(kitti::format_oxts(records), "again");
    CHECK(again[0].wu == o.wu);
    CHECK(again[0].lon == o.lon);

    const auto error = [](const std::string& text) {
        return error_of([&] { kitti::parse_oxts(text, "oxts/0001.txt"); });
    };
    CHECK(error(oxts_line.substr(0, oxts_line.rfind(' '))) == "oxts/0001.txt:1: expected 30 oxts fields, got 29");
    CHECK(error("95" + oxts_line.substr(oxts_line.find(' '))).find("field 1 'lat'") != std::string::npos);
    CHECK(error(oxts_line.substr(0, oxts_line.size() - 1) + "x") == "oxts/0001.txt:1: field 30 'orimode': not an integer: 'x'");
    CHECK(error("") == "oxts/0001.txt: no oxts lines");
}

TEST_CASE("poses from oxts follow the devkit: Mercator at the first latitude, R = Rz Ry Rx, camera axes") {
    // The devkit's projection, written out: x = s lon pi r / 180, y = s r log(tan((90 + lat) pi / 360)).
    const double s = std::cos(49.0 * std::numbers::pi / 180), r = 6378137.0;
    const Eigen::Vector2d m = kitti::mercator(49.0, 8.4, s);
    CHECK(m.x() == doctest::Approx(s * 8.4 * std::numbers::pi * r / 180));
    CHECK(m.y() == doctest::Approx(s * r * std::log(std::tan((90 + 49.0) * std::numbers::pi / 360))));

    // Heading north (yaw pi/2), 10 m north and 2 m east: 10 m ahead and 2 m to the right.
    const std::vector<kitti::Oxts> drive{oxts_at(0, 0, std::numbers::pi / 2), oxts_at(2, 10, std::numbers::pi / 2)};
    kitti::Calibration none;  // no extrinsics: the camera at the IMU
    const auto poses = kitti::camera_poses(drive, none);
    REQUIRE(poses.size() == 2);
    CHECK(poses[0].isApprox(Eigen::Isometry3d::Identity()));
    const Eigen::Vector3d t = poses[1].translation();
    CHECK(t.x() == doctest::Approx(2).epsilon(1e-6));
    CHECK(t.y() == doctest::Approx(0).epsilon(1e-6));
    CHECK(t.z() == doctest::Approx(10).epsilon(1e-6));

    // Turned 90 degrees to the left: what is now straight ahead was to the left (-x) before.
    const std::vector<kitti::Oxts> turn{oxts_at(0, 0, 0), oxts_at(0, 0, std::numbers::pi / 2)};
    const Eigen::Vector3d ahead = kitti::camera_poses(turn, none)[1] * Eigen::Vector3d(0, 0, 5);
    CHECK(ahead.x() == doctest::Approx(-5));
    CHECK(ahead.z() == doctest::Approx(0).epsilon(1e-9));

    // Nose down (pitch > 0): a point straight ahead now lies below (+y) the level frame 0's axis.
    kitti::Oxts down = drive[0];
    down.pitch = 0.1;
    const Eigen::Vector3d p = kitti::camera_poses(std::vector{drive[0], down}, none)[1] * Eigen::Vector3d(0, 0, 10);
    CHECK(p.y() == doctest::Approx(10 * std::sin(0.1)));

    // With KITTI's extrinsics the same motion is R_rect Tr_velo_cam Tr_imu_velo of it.
    kitti::Calibration c;
    c.r0_rect = kitti::Matrix33::Identity();
    kitti::Matrix34 velo = kitti::Matrix34::Zero();
    velo(0, 1) = -1, velo(1, 2) = -1, velo(2, 0) = 1, velo(1, 3) = -0.08;  // the camera 8 cm above the LiDAR
    c.tr_velo_to_cam = velo;
    c.tr_imu_to_velo = kitti::Matrix34::Identity();
    CHECK(kitti::camera_poses(drive, c)[1].translation().isApprox(t, 1e-9));
}

TEST_CASE("tracking calib files spell three keys their own way; they read into the same fields") {
    const std::string values12 = " 1 0 0 0 0 1 0 0 0 0 1 0", values9 = " 1 0 0 0 1 0 0 0 1";
    const std::string text = "P0:" + values12 + "\nP1:" + values12 + "\nP2:" + values12 + "\nP3:" + values12 +
                             "\nR_rect" + values9 + "\nTr_velo_cam" + values12 + "\nTr_imu_velo" + values12 + "\n";
    const kitti::Calibration c = kitti::parse_calib(text, "calib/0000.txt");
    CHECK(c.r0_rect.has_value());
    CHECK(c.tr_velo_to_cam.has_value());
    CHECK(c.tr_imu_to_velo.has_value());
    CHECK(error_of([&] { kitti::parse_calib("P2:" + values12 + "\nR_rect" + values9 + "\nR0_rect:" + values9, "c"); }) ==
          "c:3: duplicate calibration key 'R0_rect'");
}

TEST_CASE("a tracking root reads into sequences: frames by index, poses, LiDAR by track, images") {
    const test::TempDir dir;
    const fs::path root = dir.path();
    spit(root / "label_02" / "0000.txt", tracking_text);
    spit(root / "calib" / "0000.txt", "P2: 700 0 600 0 0 700 180 0 0 0 1 0\n");
    spit(root / "oxts" / "0000.txt", kitti::format_oxts(std::vector{oxts_at(0, 0, 0), oxts_at(1.4, 0, 0), oxts_at(2.8, 0, 0)}));
    spit(root / "lidar" / "0000.txt", "1 0 Van 0 0 -1.8 294.9 156.0 452.2 284.6 2.0 1.82 4.43 -4.65 1.77 13.6 -2.12 0.95\n");
    fs::create_directories(root / "image_02" / "0000");
    Image grey = Image::from_shape({std::size_t(3), std::size_t(4), std::size_t(3)});
    grey.fill(0.5f);
    io::write_png(root / "image_02" / "0000" / "000001.png", grey);
    spit(root / "ImageSets" / "train.txt", "0000\n");

    const auto sequences = data::read_sequences(root, "train");
    REQUIRE(sequences.size() == 1);
    const data::Sequence& s = sequences[0];
    CHECK(s.id == "0000");
    CHECK(s.has_poses);
    REQUIRE(s.frames.size() == 3);  // one per oxts line
    CHECK(s.frames[0].labels.size() == 2);
    CHECK(s.frames[1].labels.size() == 2);
    CHECK(s.frames[2].labels.empty());
    CHECK(s.frames[1].lidar.size() == 1);
    CHECK(s.frames[1].lidar[0].track_id == 0);
    CHECK(s.frames[1].lidar[0].object.score == doctest::Approx(0.95));
    CHECK(s.frames[2].pose.translation().z() == doctest::Approx(2.8).epsilon(1e-6));
    CHECK(!s.frames[0].image);
    CHECK(s.frames[1].image == root / "image_02" / "0000" / "000001.png");
    CHECK(s.width == 4);  // the first image's size
    CHECK(s.height == 3);
    CHECK(s.rate == 10);  // no world.json: KITTI's 10 Hz
    CHECK(data::sequence_ids(root, "all") == std::vector<std::string>{"0000"});

    // A label beyond the oxts' frames is an error, not a frame made up.
    spit(root / "oxts" / "0000.txt", oxts_line + "\n");
    CHECK(error_of([&] { data::read_sequence(root, "0000"); }).find("frame 1 is beyond the sequence's 1 frames") !=
          std::string::npos);
    CHECK(error_of([&] { data::read_sequence(root, "../0000"); }).find("bad sequence id") != std::string::npos);
}
