// The Python module `r4d._r4d` (python/r4d/__init__.py re-exports it): the C++ estimator from
// Python. A model file opens as its composition (models::open, the library's one reader),
// frames come from numpy arrays or from a KITTI root, predictions go back as numpy arrays.
// predict releases the GIL, so threads that share one Predictor predict at once (Estimator::
// predict is const and thread-safe). r4d::Error is raised as r4d.Error (a ValueError) with the
// library's message; arrays of a wrong dtype or shape are TypeErrors and ValueErrors that name
// the argument.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <r4d/eval/evaluate.hpp>
#include <r4d/models/predictor.hpp>
#include <r4d/models/train_root.hpp>
#include <r4d/version.hpp>

#include <nlohmann/json.hpp>

#include "common/figures.hpp"  // r4d predict --draw's picture (apps/common, Cairo)

#include <cstring>
#include <filesystem>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace py = pybind11;
namespace fs = std::filesystem;
using namespace r4d;

namespace {

// ---- arrays in ---------------------------------------------------------------------------------
// A float64 copy of `a`, which must hold numbers (a bool, object or string array is a TypeError)
// of `cols` columns (0: a vector) and any number of rows.
py::array_t<double, py::array::c_style> numbers(const py::handle& a, const char* name, py::ssize_t cols) {
    const py::array arr = py::array::ensure(a);
    if (!arr) throw py::type_error(std::string(name) + ": expected an array of numbers");
    const char kind = arr.dtype().kind();
    if (kind != 'f' && kind != 'i' && kind != 'u')
        throw py::type_error(std::string(name) + ": expected an array of numbers, got dtype " +
                             std::string(py::str(arr.dtype())));
    const auto out = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(arr);
    const bool shape_ok = cols == 0 ? out.ndim() == 1 : out.ndim() == 2 && out.shape(1) == cols;
    if (!shape_ok && !(out.size() == 0 && cols > 0))
        throw py::value_error(std::string(name) + ": expected shape " + (cols == 0 ? "(n,)" : "(n, " + std::to_string(cols) + ")") +
                              ", got " + std::string(py::str(py::cast(std::vector<py::ssize_t>(arr.shape(), arr.shape() + arr.ndim())))));
    return out;
}

std::vector<Box2D> boxes(const py::handle& a, const char* name) {
    const auto m = numbers(a, name, 4);
    std::vector<Box2D> out;
    const double* p = m.data();
    for (py::ssize_t i = 0; i < (m.ndim() == 2 ? m.shape(0) : 0); ++i, p += 4)
        out.emplace_back(p[0], p[1], p[2], p[3], std::string(name) + " row " + std::to_string(i));
    return out;
}

template <class T>
std::vector<T> list_of(const py::handle& a, const char* name, std::size_t n, T fallback) {
    if (a.is_none()) return std::vector<T>(n, fallback);
    std::vector<T> v;
    try {
        v = a.cast<std::vector<T>>();
    } catch (const py::cast_error&) {
        throw py::type_error(std::string(name) + ": expected a list of " + (std::is_same_v<T, std::string> ? "strings" : "numbers"));
    }
    if (v.size() != n)
        throw py::value_error(std::string(name) + ": expected " + std::to_string(n) + " entries, got " + std::to_string(v.size()));
    return v;
}

std::vector<double> vector_of(const py::handle& a, const char* name, std::size_t n, double fallback) {
    if (a.is_none()) return std::vector<double>(n, fallback);
    const auto v = numbers(a, name, 0);
    if (std::size_t(v.size()) != n)
        throw py::value_error(std::string(name) + ": expected " + std::to_string(n) + " entries, got " + std::to_string(v.size()));
    return {v.data(), v.data() + v.size()};
}

Camera camera_of(const py::handle& a) {
    const py::array arr = py::array::ensure(a);
    if (!arr || arr.ndim() != 2 || arr.shape(0) != 3 || (arr.shape(1) != 4 && arr.shape(1) != 3))
        throw py::value_error("camera: expected a 3 x 4 projection (KITTI's P2) or a 3 x 3 matrix");
    const auto c = numbers(arr, "camera", arr.shape(1));
    Projection P = Projection::Zero();
    const int cols = int(arr.shape(1));
    for (int r = 0; r < 3; ++r)
        for (int k = 0; k < cols; ++k) P(r, k) = c.data()[r * cols + k];
    return Camera(P, "camera");
}

// A frame from arrays (see r4d.Frame's docstring in python/r4d/__init__.py).
Frame make_frame(std::string id, const py::object& camera, int width, int height, const py::object& target_boxes,
                 const py::object& target_classes, const py::object& target_distances, const py::object& target_tracks,
                 const py::object& reference_boxes, const py::object& reference_distances, const py::object& reference_kinds,
                 const py::object& reference_classes, const py::object& reference_confidences, const py::object& image) {
    Frame f;
    f.id = std::move(id);
    f.camera = camera_of(camera);
    f.width = width, f.height = height;
    const std::vector<Box2D> tb = boxes(target_boxes, "target_boxes");
    const auto tc = list_of<std::string>(target_classes, "target_classes", tb.size(), "Car");
    const auto td = vector_of(target_distances, "target_distances", tb.size(), std::numeric_limits<double>::quiet_NaN());
    const auto tt = list_of<int>(target_tracks, "target_tracks", tb.size(), -1);
    for (std::size_t i = 0; i < tb.size(); ++i) {
        Target t{tb[i], tc[i], std::nullopt, tt[i]};
        if (!target_distances.is_none()) {  // ground truth, for evaluate
            require(std::isfinite(td[i]) && td[i] > 0, "target_distances", "entry ", i, " must be finite and positive, got ", td[i]);
            t.distance = td[i];
        }
        f.targets.push_back(std::move(t));
    }
    const std::vector<Box2D> rb = reference_boxes.is_none() ? std::vector<Box2D>{} : boxes(reference_boxes, "reference_boxes");
    if (!rb.empty() && reference_distances.is_none()) throw py::value_error("reference_distances: needed with reference_boxes");
    const auto rd = vector_of(reference_distances, "reference_distances", rb.size(), 0);
    const auto rk = list_of<std::string>(reference_kinds, "reference_kinds", rb.size(), "lidar");
    const auto rc = list_of<std::string>(reference_classes, "reference_classes", rb.size(), "");
    const auto rconf = vector_of(reference_confidences, "reference_confidences", rb.size(), 1.0);
    for (std::size_t i = 0; i < rb.size(); ++i) f.references.push_back(Reference{rb[i], rd[i], reference_kind(rk[i]), rconf[i], rc[i]});
    if (!image.is_none()) {
        const py::array arr = py::array::ensure(image);
        if (!arr || arr.dtype().kind() != 'f')
            throw py::type_error("image: expected a float array (H, W, 3) with values in [0, 1]");
        const auto im = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(arr);
        if (im.ndim() != 3 || im.shape(2) != 3) throw py::value_error("image: expected shape (H, W, 3)");
        Image img = xt::empty<float>({std::size_t(im.shape(0)), std::size_t(im.shape(1)), std::size_t(3)});
        std::memcpy(img.data(), im.data(), sizeof(float) * img.size());
        for (const float v : img)
            if (!std::isfinite(v)) throw Error("image", "a value is not finite");
        f.image = std::move(img);
    }
    graph::validate(f);  // sizes, boxes, distances, the camera: r4d.Error with what and where
    return f;
}

py::array_t<double> array(const std::vector<double>& v) {
    py::array_t<double> a(py::ssize_t(v.size()));
    std::copy(v.begin(), v.end(), a.mutable_data());
    return a;
}

// ---- predictions out -----------------------------------------------------------------------------
// One frame's predictions: per-target arrays, and per target its references and fusion weights.
py::dict prediction_dict(const Frame& f, const std::vector<TargetPrediction>& pred) {
    const std::size_t n = pred.size();
    std::vector<double> distance(n);
    bool spread = n > 0 && pred.front().spread.known();
    for (std::size_t t = 0; t < n; ++t) distance[t] = pred[t].distance;
    py::dict out;
    out["id"] = f.id;
    out["distance"] = array(distance);
    if (spread) {
        std::vector<double> below(n), above(n), i80(2 * n), i90(2 * n);
        for (std::size_t t = 0; t < n; ++t) {
            below[t] = pred[t].spread.below, above[t] = pred[t].spread.above;
            const Interval a = pred[t].interval(0.8), b = pred[t].interval(0.9);
            i80[2 * t] = a.low, i80[2 * t + 1] = a.high, i90[2 * t] = b.low, i90[2 * t + 1] = b.high;
        }
        out["spread_below"] = array(below);
        out["spread_above"] = array(above);
        out["interval80"] = array(i80).attr("reshape")(py::ssize_t(n), 2);
        out["interval90"] = array(i90).attr("reshape")(py::ssize_t(n), 2);
    }
    py::list refs, weights;
    for (const TargetPrediction& p : pred) {
        py::array_t<std::int64_t> idx(py::ssize_t(p.references.size()));
        std::copy(p.references.begin(), p.references.end(), idx.mutable_data());
        refs.append(idx);
        weights.append(array(p.weights));
    }
    out["references"] = refs;
    out["weights"] = weights;
    return out;
}

// ---- frames out (to look at them) ----------------------------------------------------------------
py::dict frame_dict(const Frame& f) {
    py::dict d;
    d["id"] = f.id;
    d["width"] = f.width, d["height"] = f.height;
    std::vector<double> P(12), tb, td, rb, rd, rconf;
    for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 4; ++k) P[std::size_t(4 * r + k)] = f.camera.P()(r, k);
    std::vector<std::string> tc, rk, rc;
    std::vector<int> tt;
    for (const Target& t : f.targets) {
        tb.insert(tb.end(), {t.box.x1(), t.box.y1(), t.box.x2(), t.box.y2()});
        tc.push_back(t.type), tt.push_back(t.track);
        td.push_back(t.distance.value_or(std::numeric_limits<double>::quiet_NaN()));
    }
    for (const Reference& r : f.references) {
        rb.insert(rb.end(), {r.box.x1(), r.box.y1(), r.box.x2(), r.box.y2()});
        rd.push_back(r.distance), rconf.push_back(r.confidence);
        rk.push_back(to_string(r.kind)), rc.push_back(r.type);
    }
    d["camera"] = array(P).attr("reshape")(3, 4);
    d["target_boxes"] = array(tb).attr("reshape")(py::ssize_t(f.targets.size()), 4);
    d["target_classes"] = tc;
    d["target_distances"] = array(td);
    d["target_tracks"] = tt;
    d["reference_boxes"] = array(rb).attr("reshape")(py::ssize_t(f.references.size()), 4);
    d["reference_distances"] = array(rd);
    d["reference_kinds"] = rk;
    d["reference_classes"] = rc;
    d["reference_confidences"] = array(rconf);
    d["has_image"] = f.image.has_value();
    return d;
}

// ---- the predictor ----------------------------------------------------------------------------
struct PyPredictor {
    models::Predictor p;

    // `batch` frames at a time: 1, as `r4d predict` does, gives its numbers bit for bit.
    std::vector<std::vector<TargetPrediction>> run(const std::vector<const Frame*>& frames, int batch) const {
        if (batch < 1) throw py::value_error("batch: expected 1 or more, got " + std::to_string(batch));
        py::gil_scoped_release unlocked;
        std::vector<std::vector<TargetPrediction>> out;
        for (std::size_t i = 0; i < frames.size(); i += std::size_t(batch)) {
            const std::size_t n = std::min(frames.size() - i, std::size_t(batch));
            for (auto& r : p.predict(std::span<const Frame* const>(frames.data() + i, n))) out.push_back(std::move(r));
        }
        return out;
    }
};

std::vector<const Frame*> frame_pointers(const py::object& frames, bool& single) {
    std::vector<const Frame*> out;
    single = py::isinstance<Frame>(frames);
    if (single) {
        out.push_back(&frames.cast<const Frame&>());
        return out;
    }
    if (!py::isinstance<py::sequence>(frames)) throw py::type_error("frames: expected an r4d.Frame or a list of them");
    for (const py::handle& h : frames) {
        if (!py::isinstance<Frame>(h)) throw py::type_error("frames: expected r4d.Frame entries, got " + std::string(py::str(h.get_type())));
        out.push_back(&h.cast<const Frame&>());
    }
    return out;
}

}  // namespace

PYBIND11_MODULE(_r4d, m) {
    m.doc() = "r4d: long-range distance estimation with reference objects (the C++ estimator)";
    m.attr("__version__") = R4D_VERSION_STRING;
    m.attr("source_models_dir") = R4D_SOURCE_MODELS_DIR;  // the build tree's bundled models ("" when installed elsewhere)
    static py::exception<Error> error(m, "Error", PyExc_ValueError);
    py::register_exception_translator([](std::exception_ptr e) {
        try {
            if (e) std::rethrow_exception(e);
        } catch (const Error& x) {
            error(x.what());
        }
    });

    py::class_<Frame>(m, "Frame")
        .def(py::init(&make_frame), py::arg("id") = "frame", py::arg("camera"), py::arg("width"), py::arg("height"),
             py::arg("target_boxes"), py::arg("target_classes") = py::none(), py::arg("target_distances") = py::none(),
             py::arg("target_tracks") = py::none(), py::arg("reference_boxes") = py::none(),
             py::arg("reference_distances") = py::none(), py::arg("reference_kinds") = py::none(),
             py::arg("reference_classes") = py::none(), py::arg("reference_confidences") = py::none(),
             py::arg("image") = py::none())
        .def_readonly("id", &Frame::id)
        .def_property_readonly("targets", [](const Frame& f) { return f.targets.size(); })
        .def_property_readonly("references", [](const Frame& f) { return f.references.size(); })
        .def("as_dict", &frame_dict, "the frame's arrays (boxes, classes, distances, kinds, the camera)")
        .def("__repr__", [](const Frame& f) {
            return "<r4d.Frame '" + f.id + "' " + std::to_string(f.width) + "x" + std::to_string(f.height) + ", " +
                   std::to_string(f.targets.size()) + " targets, " + std::to_string(f.references.size()) + " references>";
        });

    py::class_<PyPredictor>(m, "Predictor")
        .def_property_readonly("name", [](const PyPredictor& p) { return p.p.file().name; })
        .def_property_readonly("path", [](const PyPredictor& p) { return p.p.file().path; })
        .def_property_readonly("has_spread", [](const PyPredictor& p) { return p.p.info().spread; })
        .def_property_readonly("needs_images", [](const PyPredictor& p) { return p.p.info().images; })
        .def_property_readonly("temporal", [](const PyPredictor& p) { return p.p.info().temporal; })
        .def_property_readonly("metadata", [](const PyPredictor& p) { return p.p.metadata(); })
        .def_property_readonly("load_note", [](const PyPredictor& p) { return p.p.load_note(); })
        .def(
            "predict",
            [](const PyPredictor& self, const py::object& frames, int batch) -> py::object {
                bool single = false;
                const std::vector<const Frame*> f = frame_pointers(frames, single);
                const auto pred = self.run(f, batch);
                py::list out;
                for (std::size_t i = 0; i < f.size(); ++i) out.append(prediction_dict(*f[i], pred[i]));
                return single ? py::object(out[0]) : py::object(out);
            },
            py::arg("frames"), py::arg("batch") = 1)
        .def(
            "draw",
            [](const PyPredictor& self, const Frame& f, const fs::path& path) {
                py::gil_scoped_release unlocked;
                require(!f.targets.empty(), path.string(), "frame '", f.id, "' has no target to draw");
                figures::frame_picture(f, self.p.predict(f), path);
            },
            py::arg("frame"), py::arg("path"),
            "predicts `frame` and writes r4d predict --draw's picture of it (PNG): every target with its predicted "
            "and true distance (and interval), its references coloured by fusion weight, a legend")
        .def(
            "load_frames",
            [](const PyPredictor& self, const fs::path& root, const std::string& split, bool keep_empty) {
                py::gil_scoped_release unlocked;
                return self.p.load_frames(root, split, keep_empty);
            },
            py::arg("root"), py::arg("split"), py::arg("keep_frames_without_targets") = false)
        .def(
            "evaluate_json",
            [](const PyPredictor& self, const py::object& frames, std::vector<double> bins, int batch,
               std::optional<fs::path> charts) {
                bool single = false;
                const std::vector<const Frame*> f = frame_pointers(frames, single);
                std::vector<Frame> copies;
                for (const Frame* x : f) copies.push_back(*x);
                py::gil_scoped_release unlocked;
                const eval::Evaluation e = eval::evaluate(self.p, std::span<const Frame>(copies), batch,
                                                          bins.empty() ? eval::range_bin_edges() : bins);
                if (charts) figures::evaluation_charts(e, *charts);
                return nlohmann::ordered_json(e).dump();
            },
            py::arg("frames"), py::arg("bins") = std::vector<double>{}, py::arg("batch") = 8,
            py::arg("charts") = py::none());

    m.def(
        "open_model",
        [](const std::string& model, bool sample_check, std::vector<fs::path> folders) {
            models::OpenOptions o{.folders = std::move(folders), .where = model};
            if (!sample_check) o.sample_check = models::SampleCheck::off;
            py::gil_scoped_release unlocked;
            return PyPredictor{models::open(model, o)};
        },
        py::arg("model"), py::arg("sample_check") = true, py::arg("folders") = std::vector<fs::path>{});
    m.def(
        "train_json",
        [](const fs::path& root, const std::string& split, const std::string& model, const fs::path& out,
           std::optional<int> epochs, std::optional<double> sigma, std::uint64_t seed, std::optional<std::string> val_split,
           std::optional<std::string> calibration_split, double cutoff, bool radar, bool map, std::optional<int> estimates,
           bool resume) {
            models::RootTraining r{.root = root, .split = split, .model = model, .out = out};
            r.data = {cutoff, radar, map};
            if (estimates) r.data.history = TrackHistoryOptions{.estimates = *estimates};
            r.epochs = epochs, r.sigma = sigma, r.seed = seed;
            r.val_split = std::move(val_split), r.calibration_split = std::move(calibration_split);
            r.resume = resume;
            py::gil_scoped_release unlocked;
            return models::train_root(r).dump();
        },
        py::arg("root"), py::arg("split"), py::arg("model"), py::arg("out"), py::arg("epochs") = py::none(),
        py::arg("sigma") = py::none(), py::arg("seed") = 1, py::arg("val_split") = py::none(),
        py::arg("calibration_split") = py::none(), py::arg("cutoff") = 40.0, py::arg("radar") = false,
        py::arg("map") = false, py::arg("estimates") = py::none(), py::arg("resume") = false);
    m.def("bundled_models", [](std::vector<fs::path> folders) { return models::bundled_models(folders); },
          py::arg("folders") = std::vector<fs::path>{});
}
