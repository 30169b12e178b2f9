// Parity with the PyTorch mirror (tools/torch/r4d_mirror.py): the mirror's weights, loaded with
// Estimator::load, give the mirror's distances, reference choices, fusion weights and relative
// distances on the committed frames (tests/fixtures/parity, made by make_parity_fixtures.py), for
// R4D, R4D-NA, the target-only estimator and R4D with LaplaceHead (its spreads too), with 0, 1, 7
// and 60 references (max_refs 50). Every mirror export carries a parity sample, which load checks.
// Tolerances: distances and spreads 1e-4 relative; relative distances 1e-4 relative to
// max(|d|, 1 m); fusion weights 1e-5 absolute.
//
// With R4D_PARITY_EXPORT=<dir> the test also saves r4d-initialised estimators and their
// predictions there, for make_parity_fixtures.py --check-r4d (the r4d -> PyTorch direction).
#include <doctest/doctest.h>

#include <r4d/estimator.hpp>

#include <cstdlib>
#include <fstream>

#include <nlohmann/json.hpp>

#include "../test_util.hpp"

using namespace r4d;
using nlohmann::json;

namespace {

using Trunk = backbone::ResNet<18>;
using Heads = heads<BasicAbsoluteHead<16>, BasicRelativeHead<16>>;
using Edges = edges<SharedReference, UnionEmbedding<16>, GeoDistance<16>>;
using R4D = Estimator<Trunk, nodes<RoiEmbedding<16>>, Edges, fusion::Attention<2, 16>, Heads>;
using R4D_NA = Estimator<Trunk, nodes<RoiEmbedding<16>>, Edges, fusion::Mean, Heads>;
using TargetOnly = Estimator<Trunk, nodes<RoiEmbedding<16>>, edges<>, fusion::Mean, heads<BasicAbsoluteHead<16>>>;
using R4DLaplace = Estimator<Trunk, nodes<RoiEmbedding<16>>, Edges, fusion::Attention<2, 16>,
                             heads<BasicLaplaceHead<16>, BasicRelativeHead<16>>>;

std::filesystem::path fixtures() { return test::source_dir() / "tests" / "fixtures" / "parity"; }

Trunk tiny_trunk() { return Trunk({.width = 0.0625, .last_stage = 2}); }

ReferenceKind kind_of(const std::string& s) {
    if (s == "lidar") return ReferenceKind::lidar;
    if (s == "radar") return ReferenceKind::radar;
    if (s == "map") return ReferenceKind::map;
    return ReferenceKind::other;
}

Box2D box_of(const json& b) { return Box2D(b[0].get<double>(), b[1].get<double>(), b[2].get<double>(), b[3].get<double>()); }

struct Fixture {
    json doc;
    std::vector<Frame> frames;
};

const Fixture& fixture() {
    static const Fixture fx = [] {
        Fixture f;
        std::ifstream in(fixtures() / "parity.json");
        REQUIRE(in.good());
        f.doc = json::parse(in);
        const auto images = io::read_safetensors(fixtures() / "frames.safetensors");
        for (std::size_t i = 0; i < f.doc["frames"].size(); ++i) {
            const json& fj = f.doc["frames"][i];
            Frame fr;
            fr.id = fj["id"];
            fr.width = fj["width"];
            fr.height = fj["height"];
            const auto& t = images.tensors.at("image." + std::to_string(i));
            Image img = xt::zeros<float>({std::size_t(fr.height), std::size_t(fr.width), std::size_t(3)});
            for (std::size_t k = 0; k < img.size(); ++k) img.data()[k] = t.values[k] / 255.0f;  // as the mirror
            fr.image = img;
            for (const json& tj : fj["targets"]) fr.targets.push_back({box_of(tj["box"]), "", tj["distance"].get<double>()});
            for (const json& rj : fj["references"])
                fr.references.push_back({box_of(rj["box"]), rj["distance"].get<double>(), kind_of(rj["kind"]),
                                         rj["confidence"].get<double>()});
            f.frames.push_back(std::move(fr));
        }
        return f;
    }();
    return fx;
}

double relative_difference(double a, double b, double floor = 1e-3) {
    return std::abs(a - b) / std::max(std::abs(b), floor);
}

// Compares r4d's predictions on the fixture frames with a list in the mirror's JSON form.
template <class Est>
void check_against(Est& est, const json& want, double& worst_distance, double& worst_weight) {
    const auto& frames = fixture().frames;
    REQUIRE(want.size() == frames.size());
    for (std::size_t fi = 0; fi < frames.size(); ++fi) {
        const auto got = est.predict(frames[fi]);
        REQUIRE(got.size() == want[fi].size());
        for (std::size_t t = 0; t < got.size(); ++t) {
            CAPTURE(fi);
            CAPTURE(t);
            const json& w = want[fi][t];
            CHECK(got[t].references == w["references"].get<std::vector<int>>());
            const double dd = relative_difference(got[t].distance, w["distance"].get<double>());
            CHECK(dd <= 1e-4);
            worst_distance = std::max(worst_distance, dd);
            const double spread = w["spread"].get<double>();
            CHECK((spread > 0) == got[t].spread.known());
            if (spread > 0) {  // the mirror's spread below and above the distance, and the tail
                const auto sides = w["spread_sides"].get<std::vector<double>>();
                REQUIRE(sides.size() == 3);
                CHECK(relative_difference(got[t].spread.below, sides[0]) <= 1e-4);
                CHECK(relative_difference(got[t].spread.above, sides[1]) <= 1e-4);
                CHECK(got[t].spread.tail == doctest::Approx(sides[2]));
            }
            const auto weights = w["weights"].get<std::vector<double>>();
            const auto relative = w["relative"].get<std::vector<double>>();
            REQUIRE(got[t].weights.size() == weights.size());
            REQUIRE(got[t].relative.size() == relative.size());
            for (std::size_t q = 0; q < weights.size(); ++q) {
                const double dw = std::abs(got[t].weights[q] - weights[q]);
                CHECK(dw <= 1e-5);
                worst_weight = std::max(worst_weight, dw);
                // d_target - d_ref passes through 0: relative to at least 1 m.
                CHECK(relative_difference(got[t].relative[q], relative[q], 1.0) <= 1e-4);
            }
        }
    }
}

json predictions_json(const std::vector<std::vector<TargetPrediction>>& all) {
    json out = json::array();
    for (const auto& frame : all) {
        json f = json::array();
        for (const auto& p : frame)
            f.push_back({{"distance", p.distance}, {"references", p.references}, {"weights", p.weights},
                         {"relative", p.relative}, {"spread", p.spread.mean()}});
        out.push_back(f);
    }
    return out;
}

template <class Est>
void check_model(const std::string& name) {
    Est est({}, tiny_trunk());
    const json& model = fixture().doc["models"][name];
    CHECK(est.signature() == model["signature"].get<std::string>());
    const auto report = est.load(fixtures() / (name + ".safetensors"));
    CHECK_MESSAGE(report.sample_checked, report.note);  // the mirror's own sample, re-run in C++
    MESSAGE(name << ": the mirror's parity sample differs by " << report.sample_difference << " of its tolerance");
    double worst_distance = 0, worst_weight = 0;
    check_against(est, model["predictions"], worst_distance, worst_weight);
    MESSAGE(name << ": max relative distance difference " << worst_distance << ", max weight difference "
                 << worst_weight);

    // The r4d -> PyTorch direction: r4d's own initialisation, saved for the mirror to load.
    if (const char* dir = std::getenv("R4D_PARITY_EXPORT"); dir && *dir) {
        Est fresh({.seed = 42}, Trunk({.width = 0.0625, .last_stage = 2, .seed = 43}));
        std::filesystem::create_directories(dir);
        fresh.save(std::filesystem::path(dir) / (name + ".safetensors"));
        std::vector<std::vector<TargetPrediction>> all;
        for (const Frame& f : fixture().frames) all.push_back(fresh.predict(f));
        std::ofstream(std::filesystem::path(dir) / (name + ".json")) << predictions_json(all).dump();
    }
}

}  // namespace

TEST_CASE("parity with the PyTorch mirror: R4D (attention)") { check_model<R4D>("r4d"); }
TEST_CASE("parity with the PyTorch mirror: R4D-NA (mean)") { check_model<R4D_NA>("r4d_na"); }
TEST_CASE("parity with the PyTorch mirror: target only") { check_model<TargetOnly>("target_only"); }
TEST_CASE("parity with the PyTorch mirror: R4D with LaplaceHead (distance and spread)") {
    check_model<R4DLaplace>("r4d_laplace");
}

// R4D_MIRROR_TRAINED=<file>: a tiny-r4d-laplace model the mirror trained under torchrun (CTest
// r4d_test_parity_torchrun_train); without it the case has nothing to check.
TEST_CASE("a model trained by the mirror under torchrun loads in C++ and passes its own parity sample") {
    const char* file = std::getenv("R4D_MIRROR_TRAINED");
    if (!file || !*file) return;
    R4DLaplace est({}, tiny_trunk());
    const auto report = est.load(file);
    CHECK_MESSAGE(report.sample_checked, report.note);
    CHECK(report.sample_difference <= 1.0);
    MESSAGE("the mirror-trained model's parity sample differs by " << report.sample_difference << " of its tolerance");
    const auto p = est.predict(fixture().frames[2]);
    REQUIRE(!p.empty());
    CHECK(p[0].spread.known());
}

TEST_CASE("the fixtures cover zero, one and many references, and selection beyond max_refs") {
    std::vector<std::size_t> counts;
    for (const Frame& f : fixture().frames) counts.push_back(f.references.size());
    CHECK(counts == std::vector<std::size_t>{0, 1, 7, 60});
    const json& p = fixture().doc["models"]["r4d"]["predictions"];
    CHECK(p[3][0]["references"].size() == 50);  // 60 references, the 50 nearest chosen
}
