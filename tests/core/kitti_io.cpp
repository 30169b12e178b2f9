// KITTI reading and writing: every parser error path names file, line, field and value; DontCare
// is kept; write -> read is lossless, and KITTI's original files come back byte for byte.
#include <doctest/doctest.h>

#include <r4d/io/kitti.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/temp_dir.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace r4d;

namespace {

const char* const car_line = "Car 0.00 0 1.85 387.63 181.54 423.81 203.12 1.67 1.87 3.69 -16.53 2.39 58.49 1.57";
const char* const p2_line =
    "P2: 7.070493000000e+02 0.000000000000e+00 6.040814000000e+02 4.575831000000e+01 0.000000000000e+00 "
    "7.070493000000e+02 1.805066000000e+02 -3.454157000000e-01 0.000000000000e+00 0.000000000000e+00 "
    "1.000000000000e+00 4.981016000000e-03";

std::string slurp(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    REQUIRE(in.good());
    std::ostringstream os;
    os << in.rdbuf();
    return os.str();
}

void spit(const fs::path& path, const std::string& text) {
    fs::create_directories(path.parent_path());
    std::ofstream(path, std::ios::binary) << text;
}

using test::error_of;

std::string parse_error(const std::string& text) {
    return error_of([&] { kitti::parse_labels(text, "labels/000042.txt"); });
}

// A label line with field `index` (1-based) replaced by `value`.
std::string car_with(int index, const std::string& value) {
    std::istringstream in(car_line);
    std::string token, line;
    for (int i = 1; in >> token; ++i) line += (i > 1 ? " " : "") + (i == index ? value : token);
    return line;
}

}  // namespace

TEST_CASE("a label line gives every KITTI field") {
    const auto objects = kitti::parse_labels(std::string(car_line) + "\n", "x.txt");
    REQUIRE(objects.size() == 1);
    const Object3D& o = objects[0];
    CHECK(o.type == "Car");
    CHECK(o.truncated == 0.0);
    CHECK(o.occluded == 0);
    CHECK(o.alpha == 1.85);
    CHECK(o.box == Box2D(387.63, 181.54, 423.81, 203.12));
    CHECK(o.height == 1.67);
    CHECK(o.width == 1.87);
    CHECK(o.length == 3.69);
    CHECK(o.location == Eigen::Vector3d(-16.53, 2.39, 58.49));
    CHECK(o.distance() == 58.49);
    CHECK(o.rotation_y == 1.57);
    CHECK_FALSE(o.score.has_value());

    const auto scored = kitti::parse_labels(std::string(car_line) + " 0.87", "x.txt");
    REQUIRE(scored[0].score.has_value());
    CHECK(*scored[0].score == 0.87);
}

TEST_CASE("label files: lines, newlines and empty lines") {
    CHECK(kitti::parse_labels("", "x.txt").empty());
    const std::string two = std::string(car_line) + "\n" + car_line;
    CHECK(kitti::parse_labels(two, "x.txt").size() == 2);         // last line without newline
    CHECK(kitti::parse_labels(two + "\n", "x.txt").size() == 2);  // final newline ends the last line
    CHECK(kitti::parse_labels(std::string(car_line) + "\r\n", "x.txt").size() == 1);  // CRLF
    CHECK(kitti::parse_labels(std::string(car_line) + " \t\n", "x.txt").size() == 1);  // trailing blanks

    const std::string middle = parse_error(std::string(car_line) + "\n\n" + car_line + "\n");
    CHECK(middle.find("labels/000042.txt:2") != std::string::npos);
    CHECK(middle.find("empty line") != std::string::npos);
    const std::string end = parse_error(std::string(car_line) + "\n\n");
    CHECK(end.find("labels/000042.txt:2: empty line") != std::string::npos);
    CHECK(parse_error("   \n").find(":1: empty line") != std::string::npos);
}

TEST_CASE("DontCare lines are kept as DontCare objects with KITTI's placeholders") {
    const std::string text = "DontCare -1 -1 -10 503.89 169.71 590.61 190.13 -1 -1 -1 -1000 -1000 -1000 -10\n";
    const auto objects = kitti::parse_labels(text, "x.txt");
    REQUIRE(objects.size() == 1);
    CHECK(objects[0].is_dont_care());
    CHECK(objects[0].truncated == -1);
    CHECK(objects[0].occluded == -1);
    CHECK(objects[0].height == -1);
    CHECK(objects[0].location.z() == -1000);
    CHECK(objects[0].box == Box2D(503.89, 169.71, 590.61, 190.13));
    CHECK(kitti::format_labels(objects) == text);
    // The box of a DontCare region is still checked.
    CHECK(parse_error("DontCare -1 -1 -10 590.61 169.71 503.89 190.13 -1 -1 -1 -1000 -1000 -1000 -10")
              .find("inverted box") != std::string::npos);
}

TEST_CASE("a detector's 2D results: unknown 3D fields pass as detections, not as labels") {
    const std::string line = "Car -1 -1 -10 100.00 120.00 180.00 170.00 -1 -1 -1 -1000 -1000 -1000 -10 0.87";
    const Object3D d = kitti::parse_label_line(line, "det.txt:1", kitti::object_classes, true);
    CHECK(d.box == Box2D(100, 120, 180, 170));
    CHECK(d.score == doctest::Approx(0.87));
    CHECK(d.height == -1);
    CHECK(d.location.z() == -1000);
    CHECK_THROWS_WITH_AS(kitti::parse_label_line(line, "label.txt:1"), doctest::Contains("truncation must lie in [0, 1]"),
                         Error);
    // Only the placeholders pass: another negative size is still refused.
    CHECK_THROWS_WITH_AS(kitti::parse_label_line("Car 0 0 0 1 2 3 4 -2 1 1 1 1 30 0 0.5", "det.txt:1", kitti::object_classes, true),
                         doctest::Contains("negative size -2"), Error);
}

TEST_CASE("label parser errors name file, line, field and value") {
    const std::string good = std::string(car_line) + "\n";
    SUBCASE("too few and too many fields") {
        const std::string few = parse_error(good + "Car 0.00 0 1.85 387.63 181.54 423.81 203.12 1.67 1.87 3.69 -16.53 2.39 58.49");
        CHECK(few.find("labels/000042.txt:2") != std::string::npos);
        CHECK(few.find("expected 15 fields (16 with score), got 14") != std::string::npos);
        const std::string many = parse_error(std::string(car_line) + " 0.5 7");
        CHECK(many.find("labels/000042.txt:1") != std::string::npos);
        CHECK(many.find("got 17") != std::string::npos);
    }
    SUBCASE("non-numbers") {
        const std::string e = parse_error(good + car_with(9, "1.6x"));
        CHECK(e.find("labels/000042.txt:2") != std::string::npos);
        CHECK(e.find("field 9 'h'") != std::string::npos);
        CHECK(e.find("not a number: '1.6x'") != std::string::npos);
        CHECK(parse_error(car_with(14, "far")).find("field 14 'z': not a number: 'far'") != std::string::npos);
        CHECK(parse_error(car_with(12, "nan")).find("field 12 'x': not a finite number: 'nan'") != std::string::npos);
        CHECK(parse_error(car_with(5, "inf")).find("field 5 'bbox_left': not a finite number") != std::string::npos);
        CHECK(parse_error(car_with(3, "1.0")).find("field 3 'occluded': not an integer: '1.0'") != std::string::npos);
        CHECK(parse_error(std::string(car_line) + " high").find("field 16 'score': not a number") != std::string::npos);
    }
    SUBCASE("negative sizes") {
        CHECK(parse_error(car_with(9, "-1.50")).find(":1: field 9 'h': negative size -1.50") != std::string::npos);
        CHECK(parse_error(car_with(10, "-0.01")).find("field 10 'w': negative size -0.01") != std::string::npos);
        CHECK(parse_error(car_with(11, "-3")).find("field 11 'l': negative size -3") != std::string::npos);
        CHECK(kitti::parse_labels(car_with(9, "0.00"), "x.txt")[0].height == 0.0);  // zero is allowed
    }
    SUBCASE("truncation and occlusion ranges") {
        CHECK(parse_error(car_with(2, "1.20")).find("field 2 'truncated': truncation must lie in [0, 1], got 1.20") !=
              std::string::npos);
        CHECK(parse_error(car_with(2, "-0.10")).find("field 2 'truncated'") != std::string::npos);
        CHECK(parse_error(car_with(3, "4")).find("field 3 'occluded': occlusion must be 0, 1, 2 or 3, got 4") !=
              std::string::npos);
        CHECK(parse_error(car_with(3, "-1")).find("field 3 'occluded'") != std::string::npos);
        CHECK(kitti::parse_labels(car_with(3, "3"), "x.txt")[0].occluded == 3);
        CHECK(kitti::parse_labels(car_with(2, "1.00"), "x.txt")[0].truncated == 1.0);
    }
    SUBCASE("inverted boxes") {
        CHECK(parse_error(car_with(7, "300.00")).find("field 7 'bbox_right': inverted box, bbox_right 300.00 < "
                                                      "bbox_left 387.63") != std::string::npos);
        CHECK(parse_error(car_with(8, "100.00")).find("field 8 'bbox_bottom': inverted box, bbox_bottom 100.00 < "
                                                      "bbox_top 181.54") != std::string::npos);
    }
    SUBCASE("missing file") {
        const std::string e = error_of([] { kitti::read_labels("no/such/label_2/000007.txt"); });
        CHECK(e.find("no/such/label_2/000007.txt") != std::string::npos);
        CHECK(e.find("label file not found") != std::string::npos);
    }
}

TEST_CASE("labels round-trip losslessly, and KITTI's originals byte for byte") {
    const fs::path sample = r4d::test::source_dir() / "data/kitti_sample/label_2";
    int files = 0;
    for (const auto& entry : fs::directory_iterator(sample)) {
        const std::string text = slurp(entry.path());
        CHECK_MESSAGE(kitti::format_labels(kitti::read_labels(entry.path())) == text, entry.path().string());
        ++files;
    }
    CHECK(files == 20);

    // Values finer than KITTI's two decimals keep every digit.
    Object3D o;
    o.type = "Van";
    o.truncated = 0.125;
    o.occluded = 2;
    o.alpha = -1.0 / 3.0;
    o.box = Box2D(10.004, 20, 30.5, 40.123456789);
    o.height = 2.25;
    o.width = 1.9;
    o.length = 4.0001;
    o.location = {1e-7, 1.5, 123.456789};
    o.rotation_y = 3.14159;
    o.score = 0.999;
    r4d::test::TempDir dir;
    const std::vector<Object3D> written{o};
    kitti::write_labels(dir / "label_2/000001.txt", written);
    const auto back = kitti::read_labels(dir / "label_2/000001.txt");
    REQUIRE(back.size() == 1);
    CHECK(back[0].type == o.type);
    CHECK(back[0].truncated == o.truncated);
    CHECK(back[0].occluded == o.occluded);
    CHECK(back[0].alpha == o.alpha);
    CHECK(back[0].box == o.box);
    CHECK(back[0].height == o.height);
    CHECK(back[0].width == o.width);
    CHECK(back[0].length == o.length);
    CHECK(back[0].location == o.location);
    CHECK(back[0].rotation_y == o.rotation_y);
    CHECK(back[0].score == o.score);
    CHECK_FALSE(fs::exists(dir / "label_2/000001.txt.tmp"));  // written atomically
    // KITTI's own format where it is exact.
    CHECK(slurp(dir / "label_2/000001.txt").starts_with("Van 0.125 2 -0.3333333333333333 10.004 20.00 30.50 "));

    o.type = "Two words";
    CHECK(error_of([&] { kitti::format_labels(std::vector<Object3D>{o}); }).find("one word") != std::string::npos);
}

TEST_CASE("the shared KITTI labels round-trip byte for byte") {
    const fs::path labels = r4d::test::kitti_dir() / "label_2";
    if (!fs::is_directory(labels)) {
        MESSAGE("skipped: no KITTI labels at " << labels << " (set R4D_KITTI_DIR)");
        return;
    }
    int files = 0, equal = 0;
    for (const auto& entry : fs::directory_iterator(labels)) {
        ++files;
        equal += kitti::format_labels(kitti::read_labels(entry.path())) == slurp(entry.path());
    }
    CHECK(files > 0);
    CHECK(equal == files);
}

TEST_CASE("calib files: P2 only and full") {
    SUBCASE("P2 only") {
        const auto c = kitti::parse_calib(std::string(p2_line) + "\n", "calib/000000.txt");
        CHECK(c.p2.fx() == 707.0493);
        CHECK(c.p2.cx() == 604.0814);
        CHECK(c.p2.P()(0, 3) == 45.75831);
        CHECK(c.p2.P()(2, 3) == 4.981016e-03);
        CHECK_FALSE(c.full());
        CHECK(kitti::format_calib(c) == std::string(p2_line) + "\n");

        r4d::test::TempDir dir;
        kitti::write_calib(dir / "calib/000000.txt", c.p2);
        CHECK(slurp(dir / "calib/000000.txt") == std::string(p2_line) + "\n");
        CHECK(kitti::read_calib(dir / "calib/000000.txt").p2.P() == c.p2.P());
    }
    SUBCASE("full files: every matrix, and the originals byte for byte") {
        const fs::path dir = r4d::test::source_dir() / "data/kitti_sample/calib";
        const auto c = kitti::read_calib(dir / "000000.txt");
        REQUIRE(c.full());
        REQUIRE(c.p0.has_value());
        REQUIRE(c.p1.has_value());
        REQUIRE(c.p3.has_value());
        REQUIRE(c.r0_rect.has_value());
        REQUIRE(c.tr_velo_to_cam.has_value());
        REQUIRE(c.tr_imu_to_velo.has_value());
        CHECK((*c.p1)(0, 3) == -3.797842e+02);
        CHECK((*c.p3)(1, 3) == 2.330660e+00);
        CHECK((*c.r0_rect)(0, 1) == 1.009263e-02);
        CHECK((*c.r0_rect)(2, 2) == 9.999556e-01);
        CHECK((*c.tr_velo_to_cam)(1, 2) == -9.999955e-01);
        CHECK((*c.tr_imu_to_velo)(2, 3) == -7.997231e-01);
        CHECK(c.p2.fx() == 707.0493);
        int files = 0;
        for (const auto& entry : fs::directory_iterator(dir)) {
            CHECK_MESSAGE(kitti::format_calib(kitti::read_calib(entry.path())) == slurp(entry.path()),
                          entry.path().string());
            ++files;
        }
        CHECK(files == 20);
    }
    SUBCASE("values finer than %.12e survive") {
        kitti::Calibration c;
        c.p2 = Camera::pinhole(1000.0 / 3.0, 700.125, 640.1234567890123, 190);
        const auto back = kitti::parse_calib(kitti::format_calib(c), "x.txt");
        CHECK(back.p2.P() == c.p2.P());
    }
    SUBCASE("errors") {
        const auto calib_error = [](const std::string& text) {
            return error_of([&] { kitti::parse_calib(text, "calib/000003.txt"); });
        };
        const std::string p2 = std::string(p2_line) + "\n";
        CHECK(calib_error("").find("calib/000003.txt: calibration has no P2 line") != std::string::npos);
        CHECK(calib_error("P0: 1 0 0 0 0 1 0 0 0 0 1 0\n").find("no P2 line") != std::string::npos);
        CHECK(calib_error("P2: 1 2 3\n").find("calib/000003.txt:1: 'P2' needs 12 values, got 3") != std::string::npos);
        CHECK(calib_error(p2 + "R0_rect: 1 0 0 0 1 0 0 0 1 0\n").find(":2: 'R0_rect' needs 9 values, got 10") !=
              std::string::npos);
        CHECK(calib_error(p2 + "P5: 1 2\n").find(":2: unknown calibration key 'P5'") != std::string::npos);
        CHECK(calib_error(p2 + p2).find(":2: duplicate calibration key 'P2'") != std::string::npos);
        CHECK(calib_error(p2 + "\n" + "R0_rect: 1 0 0 0 1 0 0 0 1\n").find(":2: empty line") != std::string::npos);
        CHECK(calib_error("P2 7 0 6 4 0 7 1 0 0 0 1 0\n").find(":1: expected 'KEY:'") != std::string::npos);
        std::string bad = p2_line;
        bad.replace(bad.find("6.040814000000e+02"), 18, "6.04O814e+02");
        CHECK(calib_error(bad).find(":1: 'P2' value 3: not a number: '6.04O814e+02'") != std::string::npos);
        // A P2 that is no camera (zero focal length) names the file.
        CHECK(calib_error("P2: 0 0 0 0 0 0 0 0 0 0 1 0\n").find("calib/000003.txt: P2") != std::string::npos);
        CHECK(error_of([] { kitti::read_calib("nowhere/calib/000001.txt"); })
                  .find("nowhere/calib/000001.txt: calibration file not found") != std::string::npos);
        CHECK(kitti::parse_calib(p2 + "\n\n", "x.txt").p2.fx() == 707.0493);  // empty lines at the end only
    }
}

TEST_CASE("ImageSets files") {
    CHECK(kitti::parse_image_set("000000\n000003\n000007", "train.txt") ==
          std::vector<std::string>{"000000", "000003", "000007"});
    CHECK(kitti::parse_image_set("000000\n000003\n", "train.txt").size() == 2);
    const auto set_error = [](const std::string& text) {
        return error_of([&] { kitti::parse_image_set(text, "ImageSets/train.txt"); });
    };
    CHECK(set_error("000000\n\n000003\n").find("ImageSets/train.txt:2: empty line") != std::string::npos);
    CHECK(set_error("000000\n000003\n\n").find("ImageSets/train.txt:3: empty line") != std::string::npos);
    CHECK(set_error("000000\n000003 000004\n").find(":2: frame id must be one token") != std::string::npos);
    CHECK(set_error("000000\n 000003\n").find(":2: frame id must be one token") != std::string::npos);
    CHECK(set_error("000000\n000003\n000000\n").find(":3: duplicate frame id '000000' (first on line 1)") !=
          std::string::npos);
    CHECK(set_error("").find("ImageSets/train.txt: image set lists no frames") != std::string::npos);
    CHECK(error_of([] { kitti::read_image_set("none/ImageSets/val.txt"); }).find("none/ImageSets/val.txt") !=
          std::string::npos);

    const fs::path shared = r4d::test::kitti_dir() / "ImageSets/train.txt";
    if (fs::is_regular_file(shared)) {
        const auto ids = kitti::read_image_set(shared);  // its last line has no newline
        CHECK(ids.size() == 3712);
        CHECK(ids.front() == "000000");
        CHECK(ids.back() == "007479");
    }
}

TEST_CASE("Dataset opens a KITTI root and iterates a split lazily") {
    const fs::path root = r4d::test::source_dir() / "data/kitti_sample";
    const kitti::Dataset by_name(root, "sample");
    const kitti::Dataset by_path(root, (root / "ImageSets/sample.txt").string());
    CHECK(by_name.size() == 20);
    CHECK(by_name.ids() == by_path.ids());
    CHECK(by_name.split_file() == root / "ImageSets/sample.txt");

    std::size_t frames = 0, objects = 0, dont_care = 0;
    for (const kitti::FrameRecord& f : by_name) {
        CHECK(f.id == by_name.ids()[frames]);
        CHECK(f.calib.full());
        CHECK_FALSE(f.has_image());
        objects += f.labels.size();
        for (const Object3D& o : f.labels) dont_care += o.is_dont_care();
        ++frames;
    }
    CHECK(frames == 20);
    CHECK(objects == 144);   // every label line of the 20 files
    CHECK(dont_care == 79);  // as SOURCE.md counts them in the originals
    CHECK(by_name.frame(1).labels.size() == 7);
    CHECK(by_name.frame(1).labels[0].type == "Truck");
    CHECK(by_name.frame(1).labels[0].distance() == 69.44);

    const auto dataset_error = [&](const fs::path& r, const std::string& split) {
        return error_of([&] { kitti::Dataset(r, split); });
    };
    CHECK(dataset_error(root, "val").find("ImageSets/val.txt: split 'val' not found") != std::string::npos);
    CHECK(dataset_error(root, "missing/sample.txt").find("missing/sample.txt: split") != std::string::npos);
    CHECK(dataset_error(root / "nothing", "train").find("KITTI root is not a folder") != std::string::npos);
    CHECK(error_of([&] { by_name.frame(20); }).find("out of range") != std::string::npos);

    // A root with an image, and one whose split names a frame without labels.
    r4d::test::TempDir dir;
    fs::create_directories(dir / "label_2");
    fs::copy_file(root / "label_2/000001.txt", dir / "label_2/000001.txt");
    spit(dir / "ImageSets/two.txt", "000001\n000002\n");
    CHECK(dataset_error(dir.path(), "two").find("calib: KITTI root lacks its calib/ folder") != std::string::npos);
    spit(dir / "calib/000001.txt", slurp(root / "calib/000001.txt"));
    Image image = Image::from_shape({2, 3, 3});
    for (std::size_t i = 0; i < image.size(); ++i) image.data()[i] = static_cast<float>(i) / 17.0f;
    io::write_png(dir / "image_2/000001.png", image);
    const kitti::Dataset two(dir.path(), "two");
    const kitti::FrameRecord first = *two.begin();
    REQUIRE(first.has_image());
    CHECK(first.load_image().shape()[1] == 3);
    CHECK(error_of([&] { (void)*std::next(two.begin()); }).find("label_2/000002.txt: label file not found") !=
          std::string::npos);
}
