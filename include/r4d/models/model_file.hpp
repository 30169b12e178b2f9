#pragma once
// The model file: a safetensors file an estimator's save() wrote, and what its metadata records
// beside the weights, so that anyone (the `r4d` command, the examples, a user's program) reads
// it as its trainer meant:
//
//   r4d.signature   the composition (Estimator::signature); every file has it
//   r4d.reference_kinds  the reference kinds by number, JSON ["lidar", "radar", "map", "other", ...]
//                   (Estimator::save; load makes this process number them alike or refuses)
//   r4d.model       the catalogue name (models.hpp: "geometry", "image-laplace", ...)
//   r4d.data        how a root is read for the model, JSON {"cutoff": 40, "radar": false, "map": false}
//                   and, for a temporal model, "history": {"measured": 8, "estimates": 8, "max_age": 30}
//   r4d.trained_on  provenance, JSON (`r4d train`: root, split, frames, epochs, seed, ...)
//
// models::save(est, path, ModelMetadata) writes the last three; a file written by plain
// est.save(path) has only the signature, and read_model_file then finds the composition by it
// and reads the data options as DataOptions{}. Estimator::load keeps a file's metadata and
// save() writes it back, so a re-saved model keeps its name, data options and provenance.
//
// Bundled models (`r4d --model NAME`, models::open(NAME)) are NAME.safetensors in, in order: the
// folders of the R4D_MODELS_DIR environment variable (':'-separated), share/r4d/models beside
// the running executable (<prefix>/bin/../share/r4d/models: the installed ones), and the folders
// a caller adds (the `r4d` command adds the source tree's models/).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/data/frames.hpp"
#include "r4d/data/sequence_frames.hpp"
#include "r4d/io/safetensors.hpp"
#include "r4d/models.hpp"

namespace r4d::models {

// How a root is read for a model: the same at training, prediction and evaluation.
struct DataOptions {
    double cutoff = 40;  // the pseudo long-range rule: targets at z >= cutoff, LiDAR references nearer
    bool radar = false, map = false;  // radar/ and map/ references
    // A temporal model's track history (ModelInfo::temporal): per track, the LiDAR measurements
    // and own estimates it takes as references; nullopt: TrackHistoryOptions{}.
    std::optional<TrackHistoryOptions> history{};
};

inline nlohmann::ordered_json to_json(const DataOptions& d) {
    nlohmann::ordered_json j = {{"cutoff", d.cutoff}, {"radar", d.radar}, {"map", d.map}};
    if (d.history)
        j["history"] = {{"measured", d.history->measured}, {"estimates", d.history->estimates}, {"max_age", d.history->max_age}};
    return j;
}

// r4d.data's text; `where` names the file in errors.
inline DataOptions data_options_from(const std::string& text, const std::string& where) {
    DataOptions d;
    try {
        const nlohmann::ordered_json j = nlohmann::ordered_json::parse(text);
        d = {j.at("cutoff").get<double>(), j.at("radar").get<bool>(), j.at("map").get<bool>()};
        if (j.contains("history")) {
            const auto& h = j.at("history");
            d.history = TrackHistoryOptions{h.at("measured").get<int>(), h.at("estimates").get<int>(), h.at("max_age").get<double>()};
        }
    } catch (const nlohmann::json::exception& e) {
        throw Error(where, std::string("bad r4d.data metadata: ") + e.what());
    }
    require(std::isfinite(d.cutoff) && d.cutoff > 0, where, "r4d.data: cutoff must be positive, got ", d.cutoff);
    if (d.history) {
        try {
            d.history->validate();
        } catch (const Error& e) {
            throw Error(where, std::string("r4d.data: bad history: ") + e.what());
        }
    }
    return d;
}

// The frame options that read a root for model `m` with data options `d`: the targets of the
// pseudo long-range rule at d.cutoff, LiDAR references nearer (none for a model without
// references), radar and map references where d asks, images where the model needs them.
// `keep_frames_without_targets`: predict keeps them (their files are written, empty).
inline data::FrameOptions frame_options(const ModelInfo& m, const DataOptions& d, bool keep_frames_without_targets = false) {
    data::FrameOptions fo;
    fo.cutoff(d.cutoff);
    if (!m.references) fo.lidar.reset();
    if (m.references && d.radar) fo.radar = RadarOptions{};
    if (m.references && d.map) fo.map = MapOptions{};
    fo.load_images = m.images;
    fo.keep_frames_without_targets = keep_frames_without_targets;
    return fo;
}

// The options that read a tracking root (data/sequences.hpp) for model `m`: the targets of the
// pseudo long-range rule at d.cutoff with their track ids, each frame's LiDAR references nearer
// (none for a model without references), and for a temporal model its track history: the
// track's earlier LiDAR measurements (the model's own estimates come in when streamed:
// stream/sequence.hpp). A tracking root has no radar or map sidecars, nor images the loader reads.
inline data::SequenceFrameOptions sequence_options(const ModelInfo& m, const DataOptions& d,
                                                   bool keep_frames_without_targets = false) {
    require(!d.radar && !d.map && !m.images, std::string(m.name),
            "a tracking root serves the geometry models with LiDAR references (no radar, map or images yet)");
    data::SequenceFrameOptions o;
    o.rule.cutoff = d.cutoff;
    if (m.references)
        o.lidar->range = d.cutoff;
    else
        o.lidar.reset();
    o.history.reset();
    if (m.temporal) o.history = d.history.value_or(TrackHistoryOptions{});
    o.keep_frames_without_targets = keep_frames_without_targets;
    return o;
}

// ---- the named compositions by signature -------------------------------------------------------
// The signature of each composition of the catalogue (Estimator::signature), computed once.
inline const std::vector<std::pair<const ModelInfo*, std::string>>& signatures() {
    static const std::vector<std::pair<const ModelInfo*, std::string>> table = [] {
        std::vector<std::pair<const ModelInfo*, std::string>> t;
        for (const ModelInfo& m : catalogue)
            with_model(m.name, [&](const ModelInfo& info, auto* tag) {
                using Est = std::remove_pointer_t<decltype(tag)>;
                t.emplace_back(&info, make<Est>().signature());
            });
        return t;
    }();
    return table;
}

// The named composition whose signature is `signature`; nullptr when none is.
inline const ModelInfo* find_model_by_signature(std::string_view signature) {
    for (const auto& [info, s] : signatures())
        if (s == signature) return info;
    return nullptr;
}

// ---- writing -----------------------------------------------------------------------------------
struct ModelMetadata {
    DataOptions data{};
    std::string trained_on{};  // provenance, a JSON object's text; empty: none written
};

// Saves `est`, a named composition (its signature is one of the catalogue's), with r4d.model,
// r4d.data and (when given) r4d.trained_on. Entries the estimator kept from a file it loaded
// and that `m` does not set are written back (Estimator::save).
template <class Est>
void save(Est& est, const std::filesystem::path& path, const ModelMetadata& m = {}) {
    const std::string signature = est.signature();
    const ModelInfo* info = find_model_by_signature(signature);
    require(info != nullptr, path.string(), "models::save: the estimator is none of the named compositions (models.hpp): ",
            signature, "; save it with est.save(path)");
    std::map<std::string, std::string> metadata{{"r4d.model", std::string(info->name)},
                                                {"r4d.data", to_json(m.data).dump()}};
    if (!m.trained_on.empty()) metadata["r4d.trained_on"] = m.trained_on;
    est.save(path, std::move(metadata));
}

// ---- the bundled models -----------------------------------------------------------------------
// The folders searched for bundled models, in order (see the top of this file); `extra` last.
inline std::vector<std::filesystem::path> model_folders(std::span<const std::filesystem::path> extra = {}) {
    namespace fs = std::filesystem;
    std::vector<fs::path> dirs;
    if (const char* env = std::getenv("R4D_MODELS_DIR")) {
        const std::string list = env;
        for (std::size_t begin = 0; begin <= list.size();) {
            const std::size_t end = std::min(list.find(':', begin), list.size());
            if (end > begin) dirs.emplace_back(list.substr(begin, end - begin));
            begin = end + 1;
        }
    }
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) dirs.push_back(exe.parent_path().parent_path() / "share" / "r4d" / "models");
    dirs.insert(dirs.end(), extra.begin(), extra.end());
    return dirs;
}

// The bundled models, name (the file's stem) and path; of two of one name, the first folder's.
inline std::vector<std::pair<std::string, std::filesystem::path>> bundled_models(
    std::span<const std::filesystem::path> extra = {}) {
    namespace fs = std::filesystem;
    std::vector<std::pair<std::string, fs::path>> out;
    std::set<std::string> seen;
    for (const fs::path& dir : model_folders(extra)) {
        std::error_code ec;
        if (!fs::is_directory(dir, ec)) continue;
        std::vector<fs::path> files;
        for (const auto& e : fs::directory_iterator(dir, ec))
            if (e.path().extension() == ".safetensors") files.push_back(e.path());
        std::sort(files.begin(), files.end());
        for (const fs::path& f : files)
            if (seen.insert(f.stem().string()).second) out.emplace_back(f.stem().string(), f);
    }
    return out;
}

// `model` as a file when one exists, else as a bundled model's name. `where` names it in the
// error (default: `model` itself).
inline std::filesystem::path resolve_model(const std::string& model, std::span<const std::filesystem::path> extra = {},
                                           std::string_view where = {}) {
    std::error_code ec;
    if (std::filesystem::exists(model, ec)) return model;
    std::string names;
    for (const auto& [name, path] : bundled_models(extra)) {
        if (name == model) return path;
        names += (names.empty() ? "" : ", ") + name;
    }
    throw Error(where.empty() ? std::string_view(model) : where,
                "not found: no such file, and no bundled model of that name (bundled: " +
                    (names.empty() ? std::string("none found") : names) + ")");
}

// ---- reading ----------------------------------------------------------------------------------
struct ModelFile {
    std::filesystem::path path;
    std::string name;  // the catalogue name
    DataOptions data;
    std::map<std::string, std::string> metadata;  // all of the file's
};

// Reads a model file's metadata (`model`: a file or a bundled model's name, resolve_model): the
// composition by r4d.model, or without it by r4d.signature; the data options by r4d.data, or
// without it DataOptions{}. A file of no named composition is an error that names its signature.
inline ModelFile read_model_file(const std::string& model, std::span<const std::filesystem::path> extra = {},
                                 std::string_view where = {}) {
    ModelFile m;
    m.path = resolve_model(model, extra, where);
    m.metadata = io::read_safetensors(m.path).metadata;
    const std::string file = m.path.string();
    if (const auto name = m.metadata.find("r4d.model"); name != m.metadata.end()) {
        require(find_model(name->second) != nullptr, file, "unknown model '", name->second, "' (r4d.model)");
        m.name = name->second;
    } else {
        const auto signature = m.metadata.find("r4d.signature");
        require(signature != m.metadata.end(), file, "not an r4d estimator file (no r4d.signature metadata)");
        const ModelInfo* info = find_model_by_signature(signature->second);
        require(info != nullptr, file, "the file's composition is none of the named compositions (models.hpp): "
                "r4d.signature is ", signature->second, "; load it with that Estimator type's load()");
        m.name = std::string(info->name);
    }
    if (const auto data = m.metadata.find("r4d.data"); data != m.metadata.end())
        m.data = data_options_from(data->second, file);
    return m;
}

}  // namespace r4d::models
