// r4d-reproduce: what its jobs share (reproduce.hpp): the scale, the worlds, the results.
#include "reproduce.hpp"

#include <mutex>

namespace reproduce {

Scale scale_named(const std::string& name) {
    Scale s;
    s.name = name;
    if (name == "quick") {
        s.frames = 150;  // a smaller world, the same training schedule
        s.warmup = 5;
    } else if (name == "full") {
        // 4000 frames: the 2000-frame learning curve had not flattened for the image models.
        s.frames = 4000;
        s.epochs = 20;
        s.reference_dropout = models::world_reference_dropout;
    } else if (name != "standard") {
        throw UsageError{"--scale is quick, standard or full, got '" + name + "'"};
    }
    return s;
}

Scale scale(const Args& a, const fs::path& out, const std::string& fallback) {
    Scale s = scale_named(a.on("--quick") ? "quick" : a.get("--scale", fallback));
    s.states = out / "state";
    s.reference_dropout = a.number("--reference-dropout", s.reference_dropout);  // in [0, 1) (args.hpp)
    s.engine = tool::engine_flag(a);
    s.precision = tool::training_precision_flag(a, s.engine);
    s.seed = a.integer<std::uint64_t>("--seed", 1);
    if (!a.on("--resume")) fs::remove_all(s.states);
    return s;
}

sim::WorldSettings world_settings(const Scale& s, sim::Lighting lighting) {
    sim::WorldSettings w;
    w.width = s.width;
    w.height = s.height;
    w.lighting = lighting;
    return w;
}

// Writes a world unless one with the same settings, seed and split is there already (r4d-sim's
// default split is 0.2: a world it wrote is not taken for the tables' own).
void ensure_world(const fs::path& root, const sim::WorldSettings& settings, std::uint64_t seed, int frames) {
    constexpr double val_fraction = 0.25;
    if (fs::is_regular_file(root / "world.json")) {
        const auto info = sim::read_world_json(root);
        if (info.seed == seed && info.frames == frames && info.val_fraction == val_fraction &&
            sim::to_json(info.settings) == sim::to_json(settings))
            return;
    }
    std::fprintf(stderr, "writing synthetic world %s (%d frames)\n", root.string().c_str(), frames);
    sim::write_dataset(root, settings, seed, frames, val_fraction);
}

std::vector<Frame> load(const fs::path& root, const std::string& split) {
    data::FrameOptions opt;
    opt.load_images = true;
    opt.load_depth = true;
    return data::load_frames(root, split, opt);
}

// Loads both splits and says how many of their frames with targets have no reference.
Split load_world(const fs::path& root) {
    Split d{load(root, "train"), load(root, "val")};
    const auto without_references = [](const std::vector<Frame>& frames) {
        return std::count_if(frames.begin(), frames.end(),
                             [](const Frame& f) { return !f.targets.empty() && f.references.empty(); });
    };
    std::fprintf(stderr, "world %s: %zu train frames (%td with targets and no reference), %zu val frames (%td)\n",
                 root.string().c_str(), d.train.size(), without_references(d.train), d.val.size(),
                 without_references(d.val));
    return d;
}

eval::MethodRow method_row(const Row& r) { return {r.name, r.ev, r.train_seconds}; }

// The metrics schema's method row (eval/table.hpp, docs/data.md) and the job's own fields.
json row_json(const Row& r) {
    json j = method_row(r);
    for (auto& [k, v] : r.extra.items()) j[k] = v;
    return j;
}

std::string markdown_table(const std::string& title, const std::vector<Row>& rows) {
    std::vector<eval::MethodRow> list;
    for (const Row& r : rows) list.push_back(method_row(r));
    return eval::markdown_table(title, list);
}

std::string bin_label(double lo, double hi) {
    char s[64];
    if (std::isinf(hi)) std::snprintf(s, sizeof s, "%g+ m", lo);
    else std::snprintf(s, sizeof s, "%g-%g m", lo, hi);
    return s;
}

void IntervalPool::add(const eval::Evaluation& e, std::span<const Spread> raw_spreads,
                       const eval::FixedPercentage& baseline) {
    require(raw_spreads.size() == e.spreads.size(), "IntervalPool::add", "the raw spreads are not the evaluation's");
    predictions.insert(predictions.end(), e.predictions.begin(), e.predictions.end());
    truths.insert(truths.end(), e.ground_truths.begin(), e.ground_truths.end());
    spreads.insert(spreads.end(), e.spreads.begin(), e.spreads.end());
    raw.insert(raw.end(), raw_spreads.begin(), raw_spreads.end());
    baselines.insert(baselines.end(), e.spreads.size(), baseline);
}

std::vector<IntervalLine> interval_lines(const std::string& model, const std::string& condition, const IntervalPool& pool,
                                         const std::vector<double>& bins) {
    std::vector<IntervalLine> lines;
    const auto add = [&](const std::string& cond, const std::vector<std::size_t>& idx) {
        if (idx.empty()) return;
        std::vector<double> p, t;
        std::vector<Spread> sp, unc;
        std::vector<eval::FixedPercentage> base;
        for (std::size_t i : idx)
            p.push_back(pool.predictions[i]), t.push_back(pool.truths[i]), sp.push_back(pool.spreads[i]),
                unc.push_back(pool.raw[i]), base.push_back(pool.baselines[i]);
        lines.push_back({model, cond, eval::compute_metrics(p, t).abs_rel, eval::interval_metrics(p, t, sp),
                         eval::interval_metrics(p, t, unc), eval::interval_metrics(p, t, base)});
    };
    if (bins.empty()) {
        std::vector<std::size_t> all(pool.predictions.size());
        std::iota(all.begin(), all.end(), 0);
        add(condition, all);
    }
    for (std::size_t b = 0; b + 1 < bins.size(); ++b) {
        std::vector<std::size_t> idx;
        for (std::size_t i = 0; i < pool.truths.size(); ++i)
            if (pool.truths[i] >= bins[b] && pool.truths[i] < bins[b + 1]) idx.push_back(i);
        add(bin_label(bins[b], bins[b + 1]), idx);
    }
    return lines;
}

json interval_lines_json(const std::vector<IntervalLine>& lines) {
    json out = json::array();
    for (const IntervalLine& l : lines)
        out.push_back({{"model", l.model}, {"condition", l.condition}, {"abs_rel", l.abs_rel},
                       {"calibrated", json(l.calibrated)}, {"raw", json(l.raw)}, {"fixed_percentage", json(l.baseline)}});
    return out;
}

std::string interval_markdown(const std::string& title, const std::vector<IntervalLine>& lines) {
    std::ostringstream os;
    os.setf(std::ios::fixed);
    os.precision(1);
    os << "### " << title << "\n\n| model | condition | targets | Abs Rel | 80 % covers | 90 % covers | 90 % width (m) | "
       << "90 % score (m) | fixed %: 80 % covers | fixed %: 90 % covers | fixed %: 90 % width (m) | fixed %: 90 % score (m) "
       << "| 90 % covers, uncalibrated |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const IntervalLine& l : lines) {
        const eval::IntervalMetrics &c = l.calibrated, &b = l.baseline;
        os << "| " << l.model << " | " << l.condition << " | " << c.count << " | " << 100 * l.abs_rel << " | "
           << 100 * c.coverage80 << " | " << 100 * c.coverage90 << " | " << c.metres90 << " | " << c.score90 << " | "
           << 100 * b.coverage80 << " | " << 100 * b.coverage90 << " | " << b.metres90 << " | " << b.score90 << " | "
           << 100 * l.raw.coverage90 << " |\n";
    }
    os << "\n(shares and Abs Rel in %; widths in metres; the score is the mean interval (Winkler) score of the 90 % "
          "interval, lower is better; fixed % is the baseline d (1 -/+ k), k fitted on the same held-out frames as the "
          "calibration)\n\n";
    return os.str();
}

// ---- training runs --------------------------------------------------------------------------
train::TrainerOptions trainer_options(const Scale& s, const std::string& label, std::optional<double> sigma, bool trunk) {
    train::TrainerOptions t = models::world_image_recipe(s.epochs, sigma.value_or(0), s.reference_dropout);
    t.warmup_iters = s.warmup;
    t.precision = s.precision;
    t.engine = s.engine;
    t.label = s.table.empty() ? label : s.table + ": " + label;
    static std::once_flag said;  // what the CNN trunks run on, once per run (with the first trunk)
    if (trunk) std::call_once(said, [&] {
        std::fprintf(stderr, "r4d-reproduce: CNN trunks train on %s and infer on %s (fp32)\n",
                     nn::training_description(t.engine, t.precision).c_str(), nn::to_string(t.engine));
    });
    return t;
}

void finish(Report& rep, std::chrono::steady_clock::time_point start) {
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    rep.markdown += "Run time: " + std::to_string(int(seconds)) + " s\n";
    rep.write();
    check_sanity(rep);
}

void check_sanity(const Report& rep) {
    // What CI asserts of a quick run: every metric finite and in range, and R4D not worse than Zhu.
    std::map<std::string, double> abs_rel;
    for (auto& [key, list] : rep.tables.items())
        for (const auto& m : list) {
            for (const char* k : {"lt5", "lt10", "lt15"})
                require(m[k].get<double>() >= 0 && m[k].get<double>() <= 1, "r4d-reproduce", m["name"].get<std::string>(),
                        ": ", k, " outside [0, 1]");
            for (const char* k : {"abs_rel", "sq_rel", "rmse", "rmse_log"})
                require(std::isfinite(m[k].get<double>()) && m[k].get<double>() >= 0, "r4d-reproduce",
                        m["name"].get<std::string>(), ": ", k, " not finite");
            if (key == "main") abs_rel[m["name"].get<std::string>()] = m["abs_rel"].get<double>();
        }
    if (abs_rel.count("R4D") && abs_rel.count("Zhu"))
        require(abs_rel["R4D"] <= abs_rel["Zhu"], "r4d-reproduce", "sanity: R4D (Abs Rel ", abs_rel["R4D"],
                ") is worse than Zhu (", abs_rel["Zhu"], ")");
}

}  // namespace reproduce
