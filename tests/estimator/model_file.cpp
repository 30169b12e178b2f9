// Model files anyone can open (models/model_file.hpp, models/predictor.hpp), detector boxes as
// targets (data/detections.hpp) and Camera::point_at_depth.
#include <doctest/doctest.h>

#include <r4d/data/detections.hpp>
#include <r4d/eval/evaluate.hpp>
#include <r4d/models/predictor.hpp>

#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <unistd.h>

#include "../test_util.hpp"
#include "toy.hpp"

using namespace r4d;
namespace fs = std::filesystem;

namespace {

// A fresh folder, removed at the end of the test.
struct Folder {
    fs::path path = fs::temp_directory_path() / ("r4d_test_model_file_" + std::to_string(::getpid()));
    Folder() {
        fs::remove_all(path);
        fs::create_directories(path);
    }
    ~Folder() {
        std::error_code ignored;
        fs::remove_all(path, ignored);
    }
};

// The same predictions to float rounding: two estimators with the same weights can differ in the
// last bits, because Eigen's vectorised reductions over a buffer start at its first aligned
// element, so where the allocator put the buffer decides the order of a sum.
void check_same(const std::vector<TargetPrediction>& a, const std::vector<TargetPrediction>& b) {
    REQUIRE(a.size() == b.size());
    for (std::size_t t = 0; t < a.size(); ++t) {
        CHECK(a[t].distance == doctest::Approx(b[t].distance).epsilon(1e-6));
        CHECK(a[t].references == b[t].references);
        REQUIRE(a[t].weights.size() == b[t].weights.size());
        for (std::size_t k = 0; k < a[t].weights.size(); ++k)
            CHECK(a[t].weights[k] == doctest::Approx(b[t].weights[k]).epsilon(1e-5));
        REQUIRE(a[t].relative.size() == b[t].relative.size());
        for (std::size_t k = 0; k < a[t].relative.size(); ++k)
            CHECK(a[t].relative[k] == doctest::Approx(b[t].relative[k]).epsilon(1e-5));
    }
}

}  // namespace

TEST_CASE("models::open: a model saved with plain save() opens as its composition and predicts as the original") {
    Folder dir;
    const fs::path path = dir.path / "plain.safetensors";
    auto est = models::make<models::GeometryR4D>({.seed = 3});
    est.save(path);
    CHECK(io::read_safetensors(path).metadata.count("r4d.model") == 0);

    const models::Predictor p = models::open(path.string());
    CHECK(p.info().name == "geometry");
    CHECK(p.data().cutoff == 40);
    CHECK(!p.data().radar);
    CHECK(!p.data().map);
    CHECK(p.sample_checked());
    CHECK(p.load_note().empty());
    CHECK(p.estimator<models::GeometryR4D>() != nullptr);
    CHECK(p.estimator<models::GeometryR4DNA>() == nullptr);
    CHECK(p.frame_options().rule.cutoff == 40);
    CHECK(!p.frame_options().radar);

    const std::vector<Frame> frames = test::toy_frames(6, 11);
    for (const Frame& f : frames) check_same(p.predict(f), est.predict(f));
    const auto many = p.predict(std::span<const Frame>(frames));
    REQUIRE(many.size() == frames.size());
    for (std::size_t i = 0; i < frames.size(); ++i) check_same(many[i], est.predict(frames[i]));
    // the handle is a predictor of eval::evaluate
    const eval::Evaluation e = eval::evaluate(p, std::span<const Frame>(frames));
    const eval::Evaluation direct = eval::evaluate(est, std::span<const Frame>(frames));
    CHECK(e.metrics.count == direct.metrics.count);
    REQUIRE(e.predictions.size() == direct.predictions.size());
    for (std::size_t i = 0; i < e.predictions.size(); ++i)
        CHECK(e.predictions[i] == doctest::Approx(direct.predictions[i]).epsilon(1e-6));

    // SampleCheck::off loads without the sample, and says so
    const models::Predictor unchecked = models::open(path.string(), {.sample_check = models::SampleCheck::off});
    CHECK(!unchecked.sample_checked());
    CHECK(!unchecked.load_note().empty());
    check_same(unchecked.predict(frames[0]), est.predict(frames[0]));

    // another named composition is told apart by its signature
    auto na = models::make<models::GeometryR4DNA>();
    na.save(dir.path / "na.safetensors");
    CHECK(models::open((dir.path / "na.safetensors").string()).info().name == "geometry-na");
}

TEST_CASE("models::save writes the metadata; open reports it; a loaded model saved again keeps it") {
    Folder dir;
    const fs::path path = dir.path / "meta.safetensors";
    auto est = models::make<models::GeometryR4D>({.seed = 4});
    models::save(est, path, {.data = {.cutoff = 60, .radar = true, .map = false}, .trained_on = R"({"split":"s"})"});

    const models::Predictor p = models::open(path.string());
    CHECK(p.info().name == "geometry");
    CHECK(p.data().cutoff == 60);
    CHECK(p.data().radar);
    CHECK(!p.data().map);
    CHECK(p.metadata().at("r4d.model") == "geometry");
    CHECK(p.metadata().at("r4d.trained_on") == R"({"split":"s"})");
    CHECK(p.frame_options().rule.cutoff == 60);
    CHECK(p.frame_options().radar.has_value());
    CHECK(p.file().path == path);

    // Estimator::load keeps the caller's metadata and save() writes it back
    auto again = models::make<models::GeometryR4D>();
    again.load(path);
    CHECK(again.metadata().at("r4d.model") == "geometry");
    CHECK(again.metadata().count("r4d.signature") == 0);
    CHECK(again.metadata().count("r4d.sample") == 0);
    const fs::path resaved = dir.path / "resaved.safetensors";
    again.save(resaved);
    const models::ModelFile m = models::read_model_file(resaved.string());
    CHECK(m.name == "geometry");
    CHECK(m.data.cutoff == 60);
    CHECK(m.data.radar);
    CHECK(m.metadata.at("r4d.trained_on") == R"({"split":"s"})");
    // the caller's entries win over the kept ones
    again.save(resaved, {{"r4d.trained_on", "{}"}});
    CHECK(models::read_model_file(resaved.string()).metadata.at("r4d.trained_on") == "{}");

    // a bundled model: by name from R4D_MODELS_DIR
    fs::copy_file(path, dir.path / "mine.safetensors");
    ::setenv("R4D_MODELS_DIR", ("/no/such/folder:" + dir.path.string()).c_str(), 1);
    bool listed = false;
    for (const auto& [name, file] : models::bundled_models()) listed |= name == "mine" && file == dir.path / "mine.safetensors";
    CHECK(listed);
    CHECK(models::open("mine").data().cutoff == 60);
    ::unsetenv("R4D_MODELS_DIR");
}

TEST_CASE("a temporal model file records its track history; its sequence options read a tracking root with it") {
    Folder dir;
    const fs::path path = dir.path / "temporal.safetensors";
    auto est = models::make<models::GeometryTemporalR4D>({.seed = 2});
    models::save(est, path, {.data = {.cutoff = 40, .history = TrackHistoryOptions{.measured = 3, .estimates = 0, .max_age = 12}}});
    const models::Predictor p = models::open(path.string());
    CHECK(p.info().name == "geometry-temporal");
    CHECK(p.info().temporal);
    REQUIRE(p.data().history);
    CHECK(p.data().history->measured == 3);
    CHECK(p.data().history->estimates == 0);
    CHECK(p.data().history->max_age == 12);
    const data::SequenceFrameOptions o = models::sequence_options(p.info(), p.data());
    REQUIRE(o.history);
    CHECK(o.history->measured == 3);
    CHECK(o.lidar->range == 40);
    // A single-frame model reads a tracking root without the track's past; radar or images it cannot.
    const models::ModelInfo& geometry = *models::find_model("geometry");
    CHECK_FALSE(models::sequence_options(geometry, {}).history);
    CHECK_THROWS_WITH_AS(models::sequence_options(geometry, {.radar = true}), doctest::Contains("a tracking root serves"),
                         r4d::Error);
    CHECK_THROWS_AS(models::sequence_options(*models::find_model("image"), {}), r4d::Error);
    // A bad history in the file is an error naming it.
    est.save(path, {{"r4d.data", R"({"cutoff": 40, "radar": false, "map": false, "history": {"measured": -1, "estimates": 0, "max_age": 1}})"}});
    CHECK_THROWS_WITH_AS(models::open(path.string()), doctest::Contains("bad history"), r4d::Error);
    est.save(path, {{"r4d.data", R"({"cutoff": 40, "radar": false, "map": false, "history": {"measured": 1}})"}});
    CHECK_THROWS_WITH_AS(models::open(path.string()), doctest::Contains("bad r4d.data metadata"), r4d::Error);
}

TEST_CASE("the bundled model loaded and saved again from C++ keeps its metadata") {
    Folder dir;
    const fs::path bundled = test::source_dir() / "models" / "kitti-geometry.safetensors";
    const models::ModelFile original = models::read_model_file(bundled.string());
    REQUIRE(original.name == "geometry");
    auto est = models::make<models::GeometryR4D>();
    est.load(bundled);
    est.save(dir.path / "copy.safetensors");
    const models::ModelFile copy = models::read_model_file((dir.path / "copy.safetensors").string());
    for (const char* key : {"r4d.model", "r4d.data", "r4d.trained_on", "r4d.signature"})
        CHECK(copy.metadata.at(key) == original.metadata.at(key));
}

TEST_CASE("models::open: a missing file, an unknown composition and a bad r4d.data are r4d::Errors") {
    Folder dir;
    CHECK_THROWS_WITH_AS(models::open((dir.path / "none.safetensors").string()),
                         doctest::Contains("not found: no such file, and no bundled model"), r4d::Error);
    CHECK_THROWS_WITH_AS(models::open("none", {.where = "--model none"}), doctest::Contains("--model none: not found"),
                         r4d::Error);

    using Own = Estimator<backbone::None, nodes<BoxEmbedding<8>>, edges<>, fusion::Mean, heads<AbsoluteHead>>;
    Own own;
    const fs::path path = dir.path / "own.safetensors";
    own.save(path);
    CHECK_THROWS_WITH_AS(models::open(path.string()), doctest::Contains("none of the named compositions"), r4d::Error);
    CHECK_THROWS_WITH_AS(models::open(path.string()), doctest::Contains(own.signature().c_str()), r4d::Error);
    CHECK_THROWS_AS(models::save(own, dir.path / "x.safetensors"), r4d::Error);

    auto est = models::make<models::GeometryR4D>();
    const fs::path bad = dir.path / "bad.safetensors";
    est.save(bad, {{"r4d.data", R"({"cutoff": -1, "radar": false, "map": false})"}});
    CHECK_THROWS_WITH_AS(models::open(bad.string()), doctest::Contains("cutoff must be positive"), r4d::Error);
    est.save(bad, {{"r4d.data", "not json"}});
    CHECK_THROWS_WITH_AS(models::open(bad.string()), doctest::Contains("bad r4d.data metadata"), r4d::Error);
}

TEST_CASE("data::match_detections: boxes no reference covers become targets, with the overlapping label's truth") {
    Frame f;
    f.width = 200;
    f.height = 100;
    f.references.push_back({Box2D(10, 10, 50, 50), 20.0, ReferenceKind::lidar, 1.0, "Car"});
    f.targets.push_back({Box2D(100, 20, 140, 60), "Car", 70.0});
    f.targets.push_back({Box2D(150, 20, 170, 40), "Car", 90.0});
    std::vector<Object3D> detections(6);
    detections[0].type = "Car", detections[0].box = Box2D(11, 10, 50, 50);     // the reference sees it
    detections[1].type = "Car", detections[1].box = Box2D(102, 20, 140, 60);   // the first label: truth 70
    detections[2].type = "Pedestrian", detections[2].box = Box2D(60, 10, 70, 40);  // not a target class
    detections[3].type = "Truck", detections[3].box = Box2D(60, 60, 90, 90);   // no label: no truth
    detections[4].type = "Van", detections[4].box = Box2D(150, 20, 260, 40);   // clipped to 150..200: IoU 0.4
    detections[5].type = "Car", detections[5].box = Box2D(210, 10, 250, 40);   // outside the image
    const data::DetectionTargets m = data::match_detections(f, detections);
    REQUIRE(m.targets.size() == 3);
    CHECK(m.detections == std::vector<std::size_t>{1, 3, 4});
    CHECK(m.targets[0].distance == 70.0);
    CHECK(m.targets[0].type == "Car");
    CHECK(!m.targets[1].distance);
    CHECK(m.targets[2].box.x2() == 200);
    CHECK(!m.targets[2].distance);  // IoU 20x20 / 50x20 = 0.4 < 0.5
    // a looser rule takes the clipped van's truth
    const data::DetectionTargets loose = data::match_detections(f, detections, {.truth_iou = 0.3});
    CHECK(loose.targets[2].distance == 90.0);
}

TEST_CASE("Camera::point_at_depth: the point projects back to the pixel, at the depth asked") {
    Projection kitti;  // KITTI's P2 (rectified: translation terms, no skew)
    kitti << 721.5377, 0, 609.5593, 44.85728, 0, 721.5377, 172.854, 0.2163791, 0, 0, 1, 0.002745884;
    Projection skewed;
    skewed << 700, 3, 600, 40, 0.5, 710, 170, 0.2, 0.001, 0.002, 1.01, 0.003;
    for (const Projection& P : {kitti, skewed}) {
        const Camera c(P);
        for (const double z : {5.0, 42.0, 150.0}) {
            const Eigen::Vector2d pixel(812.25, 190.5);
            const Eigen::Vector3d X = c.point_at_depth(pixel, z);
            CHECK(X.z() == z);
            const Eigen::Vector2d back = c.project(X);
            CHECK(back.x() == doctest::Approx(pixel.x()).epsilon(1e-12));
            CHECK(back.y() == doctest::Approx(pixel.y()).epsilon(1e-12));
        }
    }
}

TEST_CASE("a model file records its reference kinds by number; load refuses a file whose kinds are numbered otherwise") {
    Folder dir;
    auto est = models::make<models::GeometryR4D>();
    const fs::path path = dir.path / "kinds.safetensors";
    est.save(path);
    const io::SafeTensors saved = io::read_safetensors(path);
    CHECK(nlohmann::json::parse(saved.metadata.at("r4d.reference_kinds")) == nlohmann::json(reference_kind_table()));
    CHECK(est.metadata().count("r4d.reference_kinds") == 0);  // the estimator's own entry, written anew by save

    // A file trained where a user kind was kind 4, loaded where that number names another kind.
    const ReferenceKind here = reference_kind("model-file-test-kind-here");
    std::vector<std::string> kinds = reference_kind_table();
    kinds.at(static_cast<std::size_t>(here)) = "model-file-test-kind-there";
    io::SafeTensors other = saved;
    other.metadata["r4d.reference_kinds"] = nlohmann::json(kinds).dump();
    const fs::path renumbered = dir.path / "renumbered.safetensors";
    io::write_weight_file(other, renumbered, other.metadata);
    auto loaded = models::make<models::GeometryR4D>();
    CHECK_THROWS_WITH_AS(loaded.load(renumbered), doctest::Contains("'model-file-test-kind-there' is kind"), r4d::Error);
    other.metadata["r4d.reference_kinds"] = "[1, 2]";
    io::write_weight_file(other, renumbered, other.metadata);
    CHECK_THROWS_WITH_AS(loaded.load(renumbered), doctest::Contains("bad r4d.reference_kinds metadata"), r4d::Error);
    // The same table as this process's loads, and so does a file without one (written before r4d recorded it).
    CHECK_NOTHROW(loaded.load(path));
    other.metadata.erase("r4d.reference_kinds");
    io::write_weight_file(other, renumbered, other.metadata);
    CHECK_NOTHROW(loaded.load(renumbered));

    // A model saved where user kinds exist has its parity sample exercise them (one reference each).
    const fs::path with_kind = dir.path / "with_kind.safetensors";
    est.save(with_kind);
    const auto sample = nlohmann::json::parse(io::read_safetensors(with_kind).metadata.at("r4d.sample"));
    bool exercised = false;
    for (const auto& r : sample.at("frame").at("references"))
        exercised = exercised || r.at("kind") == "model-file-test-kind-here";
    CHECK(exercised);
    CHECK_NOTHROW(loaded.load(with_kind));
}
