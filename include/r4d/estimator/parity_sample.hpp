#pragma once
// The parity sample of a weight file: a small deterministic frame and what the estimator predicted
// for it when the file was written. Estimator::save stores it; Estimator::load predicts the frame
// again and refuses the file when the outputs differ beyond the tolerances below, so a file whose
// numbers no longer compute what they computed (an altered value, a runtime that computes
// differently, an export of the PyTorch mirror that does not match r4d) fails on load, not later
// in a planner. (frugally-deep keeps a test case with every converted model for the same reason.)
//
// In the safetensors file:
//   metadata "r4d.sample"       JSON {"version": 1,
//                                 "frame": {"id", "width", "height", "camera": P (12 numbers, row-major),
//                                           "targets": [{"box": [x1, y1, x2, y2], "type"}],
//                                           "references": [{"box", "distance", "kind", "confidence", "type"}]},
//                                 "predictions": [{"distance", "spread", "references", "weights", "relative"}]}
//   tensor "r4d.sample.image"   F32 {H, W, 3} in [0, 1]: with a backbone only
//   tensor "r4d.sample.depth"   F32 {H, W, 1} metres (0: none): for a 4-channel backbone only
// Any frame will do (the PyTorch mirror writes its own); r4d's is make_sample_frame's.
// Tolerances: distance and spread 1e-3 relative; relative distances 1e-3 relative to
// max(|d|, 1 m); fusion weights 1e-3 absolute; the chosen references exactly. fp32 runs of one
// model on other CPUs or in the mirror agree to ~1e-5; a changed weight that moves no output
// of the sample by more than that is not caught.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/core/frame.hpp"
#include "r4d/core/random.hpp"
#include "r4d/io/safetensors.hpp"
#include "r4d/model/head_io.hpp"

namespace r4d::sample {

inline constexpr const char* metadata_key = "r4d.sample";
inline constexpr const char* image_key = "r4d.sample.image";
inline constexpr const char* depth_key = "r4d.sample.depth";
inline constexpr double tolerance = 1e-3;

// 3 far targets and 6 nearer references (LiDAR, radar, map) on a 192 x 64 frame; with `image`
// a uniform-noise image, with `depth` a sparse depth image (5 % of the pixels, 5 to 80 m); one
// more reference of every user kind below `known_kinds` (the kinds a model knows: a model trained
// with its own kinds has its sample exercise them).
inline Frame make_sample_frame(bool image, bool depth, std::size_t known_kinds = reference_kind_count) {
    Rng rng(0x5a3b1e);
    Frame f;
    f.id = "r4d.sample";
    f.width = 192;
    f.height = 64;
    f.camera = Camera::pinhole(200, 200, 96, 32);
    const auto box = [&](double w_lo, double w_hi) {
        const double w = rng.uniform(w_lo, w_hi), h = w * rng.uniform(0.6, 0.9);
        const double x = rng.uniform(0, f.width - w), y = rng.uniform(20, f.height - h);
        return Box2D(x, y, x + w, y + h);
    };
    for (int t = 0; t < 3; ++t) f.targets.push_back({box(6, 16), "Car", std::nullopt});
    const ReferenceKind kinds[] = {ReferenceKind::lidar, ReferenceKind::radar, ReferenceKind::map};
    for (int r = 0; r < 6; ++r)
        f.references.push_back({box(18, 40), rng.uniform(15, 70), kinds[r % 3], rng.uniform(0.5, 1.0), "Car"});
    if (image) {
        Image img = xt::zeros<float>({std::size_t(f.height), std::size_t(f.width), std::size_t(3)});
        for (float& v : img) v = static_cast<float>(rng.uniform());
        f.image = std::move(img);
    }
    if (depth) {
        Image d = xt::zeros<float>({std::size_t(f.height), std::size_t(f.width), std::size_t(1)});
        for (float& v : d)
            if (rng.bernoulli(0.05)) v = static_cast<float>(rng.uniform(5, 80));
        f.depth = std::move(d);
    }
    for (std::size_t k = reference_kind_count; k < known_kinds; ++k)
        f.references.push_back(
            {box(18, 40), rng.uniform(15, 70), static_cast<ReferenceKind>(k), rng.uniform(0.5, 1.0), "Car"});
    return f;
}

namespace detail {
inline nlohmann::json box_json(const Box2D& b) { return {b.x1(), b.y1(), b.x2(), b.y2()}; }

inline io::TensorData image_tensor(const Image& img) {
    return {"F32", {std::int64_t(img.shape()[0]), std::int64_t(img.shape()[1]), std::int64_t(img.shape()[2])},
            std::vector<float>(img.begin(), img.end())};
}

inline Image image_of(const io::TensorData& t, int height, int width, std::size_t channels, const char* what) {
    require(t.shape == std::vector<std::int64_t>{height, width, std::int64_t(channels)}, metadata_key, what,
            " has shape ", io::shape_string(t.shape), ", the frame is ", height, " x ", width, " x ", channels);
    Image img = xt::zeros<float>({std::size_t(height), std::size_t(width), channels});
    std::copy(t.values.begin(), t.values.end(), img.begin());
    return img;
}
}  // namespace detail

// Writes the sample (frame and predictions) into a file's metadata and tensors.
inline void store(io::SafeTensors& file, const Frame& f, const std::vector<TargetPrediction>& predictions) {
    nlohmann::json frame{{"id", f.id}, {"width", f.width}, {"height", f.height}};
    frame["camera"] = nlohmann::json::array();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) frame["camera"].push_back(f.camera.P()(r, c));
    frame["targets"] = nlohmann::json::array();
    for (const Target& t : f.targets) frame["targets"].push_back({{"box", detail::box_json(t.box)}, {"type", t.type}});
    frame["references"] = nlohmann::json::array();
    for (const Reference& r : f.references)
        frame["references"].push_back({{"box", detail::box_json(r.box)}, {"distance", r.distance},
                                       {"kind", to_string(r.kind)}, {"confidence", r.confidence}, {"type", r.type}});
    nlohmann::json out = nlohmann::json::array();
    for (const TargetPrediction& p : predictions) {
        nlohmann::json q{{"distance", p.distance}, {"spread", p.spread.mean()}, {"references", p.references},
                         {"weights", p.weights}, {"relative", p.relative}};
        if (p.spread.known()) q["spread_sides"] = {p.spread.below, p.spread.above, p.spread.tail};
        out.push_back(std::move(q));
    }
    file.metadata[metadata_key] = nlohmann::json{{"version", 1}, {"frame", frame}, {"predictions", out}}.dump();
    if (f.image) file.tensors[image_key] = detail::image_tensor(*f.image);
    if (f.depth) file.tensors[depth_key] = detail::image_tensor(*f.depth);
}

struct Stored {
    Frame frame;
    std::vector<TargetPrediction> predictions;
};

// The sample of a file, if it has one. A malformed sample is an error naming what is wrong.
inline std::optional<Stored> read(const io::SafeTensors& file) {
    const auto it = file.metadata.find(metadata_key);
    if (it == file.metadata.end()) return std::nullopt;
    try {
        const auto doc = nlohmann::json::parse(it->second);
        require(doc.at("version").get<int>() == 1, metadata_key, "unknown sample version ", doc.at("version").dump());
        const auto& fj = doc.at("frame");
        Stored s;
        Frame& f = s.frame;
        f.id = fj.at("id").get<std::string>();
        f.width = fj.at("width").get<int>();
        f.height = fj.at("height").get<int>();
        require(f.width > 0 && f.height > 0 && f.width <= 4096 && f.height <= 4096, metadata_key,
                "frame size ", f.width, " x ", f.height, " is out of range");
        const auto P = fj.at("camera").get<std::vector<double>>();
        require(P.size() == 12, metadata_key, "the camera needs 12 numbers, got ", P.size());
        f.camera = Camera(Eigen::Map<const Eigen::Matrix<double, 3, 4, Eigen::RowMajor>>(P.data()), metadata_key);
        const auto box = [](const nlohmann::json& b) {
            const auto v = b.get<std::vector<double>>();
            require(v.size() == 4, metadata_key, "a box needs 4 numbers, got ", v.size());
            return Box2D(v[0], v[1], v[2], v[3]);
        };
        for (const auto& t : fj.at("targets")) f.targets.push_back({box(t.at("box")), t.at("type"), std::nullopt});
        for (const auto& r : fj.at("references"))
            f.references.push_back({box(r.at("box")), r.at("distance").get<double>(),
                                    reference_kind(r.at("kind").get<std::string>()), r.at("confidence").get<double>(),
                                    r.at("type").get<std::string>()});
        if (const auto t = file.tensors.find(image_key); t != file.tensors.end())
            f.image = detail::image_of(t->second, f.height, f.width, 3, image_key);
        if (const auto t = file.tensors.find(depth_key); t != file.tensors.end())
            f.depth = detail::image_of(t->second, f.height, f.width, 1, depth_key);
        for (const auto& p : doc.at("predictions")) {
            TargetPrediction q;
            q.distance = p.at("distance").get<double>();
            // "spread" alone: a file of a model without an uncertainty head (0).
            if (const auto sides = p.find("spread_sides"); sides != p.end()) {
                const auto v = sides->get<std::vector<double>>();
                require(v.size() == 3, metadata_key, "'spread_sides' holds ", v.size(), " values, not 3");
                q.spread = {v[0], v[1], v[2]};
            } else if (const double v = p.at("spread").get<double>(); v > 0) {
                q.spread = {v, v, 1};
            }
            q.references = p.at("references").get<std::vector<int>>();
            q.weights = p.at("weights").get<std::vector<double>>();
            q.relative = p.at("relative").get<std::vector<double>>();
            s.predictions.push_back(std::move(q));
        }
        require(s.predictions.size() == f.targets.size(), metadata_key, s.predictions.size(), " predictions for ",
                f.targets.size(), " targets");
        return s;
    } catch (const nlohmann::json::exception& e) {
        throw Error(metadata_key, std::string("malformed parity sample: ") + e.what());
    }
}

// The largest difference between predictions of the sample and the stored ones, as a fraction of
// its tolerance (> 1: refused), and where it is.
struct Difference {
    double ratio = 0;       // largest difference / its tolerance
    double value = 0;       // that difference, relative or absolute
    bool relative = false;  // distances and spreads are compared relatively, fusion weights absolutely
    std::string where = "none";
};

inline Difference compare(const std::vector<TargetPrediction>& got, const std::vector<TargetPrediction>& want) {
    Difference worst;
    const auto note = [&](double diff, double tol, bool relative, auto&&... where) {
        if (!(diff / tol <= worst.ratio)) {  // NaN counts as the worst
            worst.ratio = std::isfinite(diff) ? diff / tol : INFINITY;
            worst.value = diff;
            worst.relative = relative;
            std::ostringstream os;
            (os << ... << where);
            worst.where = os.str();
        }
    };
    require(got.size() == want.size(), metadata_key, "the sample has ", want.size(), " targets, the model gave ",
            got.size());
    for (std::size_t t = 0; t < got.size(); ++t) {
        const TargetPrediction &a = got[t], &b = want[t];
        if (a.references != b.references || a.weights.size() != b.weights.size() ||
            a.relative.size() != b.relative.size()) {
            note(INFINITY, 1.0, false, "the references chosen for target ", t);
            continue;
        }
        note(std::abs(a.distance - b.distance) / std::max(std::abs(b.distance), 1e-3), tolerance, true,
             "the distance of target ", t, " (", a.distance, " m against ", b.distance, " m when saved)");
        note(std::abs(a.spread.below - b.spread.below) / std::max(std::abs(b.spread.below), 1e-3), tolerance, true,
             "the spread below target ", t, " (", a.spread.below, " m against ", b.spread.below, " m)");
        note(std::abs(a.spread.above - b.spread.above) / std::max(std::abs(b.spread.above), 1e-3), tolerance, true,
             "the spread above target ", t, " (", a.spread.above, " m against ", b.spread.above, " m)");
        note(std::abs(a.spread.tail - b.spread.tail), tolerance, false, "the tail of target ", t, " (", a.spread.tail,
             " against ", b.spread.tail, ")");
        for (std::size_t q = 0; q < a.weights.size(); ++q) {
            note(std::abs(a.weights[q] - b.weights[q]), tolerance, false, "fusion weight ", q, " of target ", t, " (",
                 a.weights[q], " against ", b.weights[q], ")");
        }
        for (std::size_t q = 0; q < a.relative.size(); ++q)
            note(std::abs(a.relative[q] - b.relative[q]) / std::max(std::abs(b.relative[q]), 1.0), tolerance, true,
                 "relative distance ", q, " of target ", t, " (", a.relative[q], " m against ", b.relative[q], " m)");
    }
    return worst;
}

}  // namespace r4d::sample
