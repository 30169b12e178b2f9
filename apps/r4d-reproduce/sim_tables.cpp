// r4d-reproduce sim: the paper's tables (and r4d's own) on the synthetic world.
#include "reproduce.hpp"

namespace reproduce {

namespace {

// ---- the tables -----------------------------------------------------------------------------
void table_main(const Split& d, const Scale& all, Report& rep, const fs::path& out, bool with_picture) {
    const Scale s = all.in("main");
    std::vector<Row> rows;
    rows.push_back(run_baseline("SVR", baselines::SVR{}, d));
    rows.push_back(run_baseline("DisNet", baselines::DisNet{}, d));
    run_fp32_and_bf16<Zhu>(rows, "Zhu", d, s, {});
    run_fp32_and_bf16<Zhu>(rows, "Zhu + LiDAR", d, s, {.in_channels = 4});
    rows.push_back(run<R4D_Geometry>("R4D, geometry only (KITTI's ratio pairs)", d, s, {.sigma = s.sigma}, s.seed));
    rows.push_back(run<R4D_GeometryGeo>("R4D, geometry only (paper pairs)", d, s, {.sigma = s.sigma}, s.seed));
    rows.push_back(run<R4D_NA>("R4D-NA", d, s, {.sigma = s.sigma}, s.seed));
    RunOptions o{.sigma = s.sigma};
    if (with_picture)
        o.inspect = [&](const Frame& f, const std::vector<TargetPrediction>& p, int i) {
            figures::frame_picture(f, p, out / ("frame_" + std::to_string(i) + ".png"));
        };
    run_fp32_and_bf16<R4D>(rows, "R4D", d, s, o);
    rep.add("main", "Main comparison (paper Tables 1 and 2)", rows);
}

// How sure a difference of Abs Rel between two models on the same targets is: the 95 % interval
// of Abs Rel(a) - Abs Rel(b) over 2000 paired bootstrap resamples of the validation targets.
std::pair<double, double> paired_abs_rel_interval(const eval::Evaluation& a, const eval::Evaluation& b) {
    require(a.ground_truths == b.ground_truths, "r4d-reproduce", "paired comparison of different targets");
    const std::size_t n = a.ground_truths.size();
    std::vector<double> gain(n);
    for (std::size_t i = 0; i < n; ++i)
        gain[i] = (std::abs(a.predictions[i] - a.ground_truths[i]) - std::abs(b.predictions[i] - b.ground_truths[i])) /
                  a.ground_truths[i];
    Rng rng(2022);
    std::vector<double> means;
    for (int r = 0; r < 2000; ++r) {
        double sum = 0;
        for (std::size_t i = 0; i < n; ++i) sum += gain[rng.below(n)];
        means.push_back(sum / static_cast<double>(n));
    }
    std::sort(means.begin(), means.end());
    return {means[50], means[1949]};
}

// Where the accuracy goes: the box-size baseline, geometry alone, the paper's node against R4D's
// (ROI + box geometry), KITTI's ratio cues, and a frozen (randomly initialised) trunk.
void table_sources(const Split& d, const Scale& all, Report& rep) {
    const Scale s = all.in("sources");
    std::vector<Row> rows;
    rows.push_back(run_baseline("DisNet (box size and class)", baselines::DisNet{}, d));
    rows.push_back(run<Zhu>("Zhu (ROI feature)", d, s, {}));
    rows.push_back(run<TargetOnly>("ROI feature + box geometry, no references", d, s, {}));
    rows.push_back(run<R4D_Geometry>("R4D, geometry only (ratio pairs)", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D_GeometryGeo>("R4D, geometry only (paper pairs)", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D_PaperNode>("R4D, paper node (ROI feature only)", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D>("R4D (ROI feature + box geometry)", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D_RatioPairs>("R4D, ratio pairs", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D>("R4D, frozen random trunk", d, s, {.sigma = s.sigma, .freeze_trunk = true}));
    // Image R4D against geometry-only R4D: the spread over training seeds and over targets.
    std::vector<double> image{rows[6].ev.metrics.abs_rel}, geometry{rows[3].ev.metrics.abs_rel},
        geometry_paper{rows[4].ev.metrics.abs_rel};
    for (std::uint64_t seed : {2, 3}) {
        const std::string of = ", seed " + std::to_string(seed);
        rows.push_back(run<R4D>("R4D (ROI feature + box geometry)" + of, d, s, {.sigma = s.sigma}, seed));
        image.push_back(rows.back().ev.metrics.abs_rel);
        rows.push_back(run<R4D_Geometry>("R4D, geometry only (ratio pairs)" + of, d, s, {.sigma = s.sigma}, seed));
        geometry.push_back(rows.back().ev.metrics.abs_rel);
        rows.push_back(run<R4D_GeometryGeo>("R4D, geometry only (paper pairs)" + of, d, s, {.sigma = s.sigma}, seed));
        geometry_paper.push_back(rows.back().ev.metrics.abs_rel);
    }
    rep.add("sources", "Where the accuracy goes (issue 15)", rows);
    const auto mean_sd = [](const std::vector<double>& v) {
        double m = 0, q = 0;
        for (double x : v) m += x / static_cast<double>(v.size());
        for (double x : v) q += (x - m) * (x - m) / static_cast<double>(v.size() - 1);
        return std::pair{100 * m, 100 * std::sqrt(q)};
    };
    const auto [lo, hi] = paired_abs_rel_interval(rows[6].ev, rows[3].ev);
    const auto [plo, phi] = paired_abs_rel_interval(rows[6].ev, rows[4].ev);
    const auto [im, isd] = mean_sd(image);
    const auto [gm, gsd] = mean_sd(geometry);
    const auto [pm, psd] = mean_sd(geometry_paper);
    char text[1024];
    std::snprintf(text, sizeof text,
                  "Image R4D minus geometry-only R4D (seed 1), Abs Rel, with the 95 %% paired bootstrap interval over "
                  "the %zu validation targets: ratio pairs %+.2f points (%+.2f to %+.2f), paper pairs %+.2f points "
                  "(%+.2f to %+.2f). Over training seeds 1-3 (mean +- sd): image R4D %.2f +- %.2f, geometry only "
                  "with ratio pairs %.2f +- %.2f, with paper pairs %.2f +- %.2f.\n\n",
                  rows[6].ev.ground_truths.size(), 100 * (rows[6].ev.metrics.abs_rel - rows[3].ev.metrics.abs_rel),
                  100 * lo, 100 * hi, 100 * (rows[6].ev.metrics.abs_rel - rows[4].ev.metrics.abs_rel), 100 * plo,
                  100 * phi, im, isd, gm, gsd, pm, psd);
    rep.markdown += text;
    std::cout << text;
    rep.fields["image_minus_geometry"] = {{"ratio_pairs_abs_rel", rows[6].ev.metrics.abs_rel - rows[3].ev.metrics.abs_rel},
                                          {"ratio_pairs_bootstrap_95", {lo, hi}},
                                          {"paper_pairs_abs_rel", rows[6].ev.metrics.abs_rel - rows[4].ev.metrics.abs_rel},
                                          {"paper_pairs_bootstrap_95", {plo, phi}},
                                          {"image_seeds", image},
                                          {"geometry_ratio_seeds", geometry},
                                          {"geometry_paper_seeds", geometry_paper}};
    rep.write();
}

// Learning curves: validation Abs Rel after every epoch, and against the number of training frames.
void table_learning(const Split& d, const Scale& all, Report& rep) {
    const Scale s = all.in("learning");
    train::TrainReport report;
    train_model<R4D>("R4D, per epoch", d.train, s, {.sigma = s.sigma}, 1, report, d.val);
    std::ostringstream md;
    md << "### Learning curve: R4D's validation metrics after each epoch\n\n| epoch | <10% | Abs Rel | train loss |\n"
       << "|---|---|---|---|\n";
    json curve = json::array();
    md.setf(std::ios::fixed);
    for (const auto& e : report.epochs) {
        md.precision(1);
        md << "| " << e.epoch << " | " << 100 * e.val->lt10 << " | " << 100 * e.val->abs_rel << " | ";
        md.precision(4);
        md << e.train_loss << " |\n";
        curve.push_back({{"epoch", e.epoch}, {"lt10", e.val->lt10}, {"abs_rel", e.val->abs_rel}, {"train_loss", e.train_loss}});
    }
    rep.fields["learning_curve_epochs"] = curve;
    rep.markdown += md.str() + "\n";
    std::cout << md.str() << "\n";
    std::vector<Row> rows;
    for (int part : {8, 4, 2, 1}) {
        const Split sub{std::vector<Frame>(d.train.begin(), d.train.begin() + static_cast<std::ptrdiff_t>(d.train.size() / part)),
                        d.val};
        const std::string of = " (" + std::to_string(sub.train.size()) + " frames)";
        for (Row r : {run_baseline("DisNet" + of, baselines::DisNet{}, sub),
                      run<R4D_GeometryGeo>("R4D, geometry only (paper pairs)" + of, sub, s, {.sigma = s.sigma}),
                      run<R4D>("R4D" + of, sub, s, {.sigma = s.sigma})}) {
            r.extra["train_frames"] = sub.train.size();
            rows.push_back(std::move(r));
        }
    }
    rep.add("learning", "Learning curve: against the number of training frames", rows);
}

void table_embeddings(const Split& d, const Scale& all, Report& rep) {
    const Scale s = all.in("embeddings");
    std::vector<Row> rows;
    rows.push_back(run<TargetOnly>("target only", d, s, {}));
    rows.push_back(run<WithReference>("+ reference", d, s, {.sigma = s.sigma}));
    rows.push_back(run<WithUnion>("+ reference + union", d, s, {.sigma = s.sigma}));
    rows.push_back(run<WithGeo>("+ reference + geo-distance", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D>("all (R4D)", d, s, {.sigma = s.sigma}));
    rep.add("embeddings", "Embeddings (paper Table 3)", rows);
}

void table_relative(const Split& d, const Scale& all, Report& rep) {
    const Scale s = all.in("relative");
    std::vector<Row> rows;
    rows.push_back(run<Zhu>("Zhu, no augmentation", d, s, {}));
    rows.push_back(run<Zhu>("Zhu, augmentation", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D_Relative>("R4D-Relative, no augmentation", d, s, {}));
    rows.push_back(run<R4D_Relative>("R4D-Relative, augmentation", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D_OneRef>("R4D-One-Ref, no augmentation", d, s, {}));
    rows.push_back(run<R4D_OneRef>("R4D-One-Ref, augmentation", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D>("R4D, no augmentation", d, s, {}));
    rows.push_back(run<R4D>("R4D, augmentation", d, s, {.sigma = s.sigma}));
    rep.add("relative", "Relative distance and augmentation (paper Table 4)", rows);
}

void table_refs(const Split& d, const Scale& all, Report& rep) {
    const Scale s = all.in("refs");
    std::vector<Row> rows;
    for (int n : {0, 1, 2, 5, 10, 20, 50}) {
        Row r = run<R4D>("R4D, at most " + std::to_string(n) + " references", d, s, {.sigma = s.sigma, .max_refs = n});
        r.extra["max_refs"] = n;
        rows.push_back(std::move(r));
    }
    rep.add("refs", "Number of references and latency (paper Table 7)", rows);
}

void table_sigma(const Split& d, const Scale& all, Report& rep) {
    const Scale s = all.in("sigma");
    std::vector<Row> rows;
    rows.push_back(run<R4D>("R4D, no augmentation", d, s, {}));
    for (double sigma : {50.0, 100.0, 200.0, 400.0}) {
        Row r = run<R4D>("R4D, sigma " + std::to_string(int(sigma)) + " m", d, s, {.sigma = sigma});
        r.extra["sigma"] = sigma;
        rows.push_back(std::move(r));
    }
    rep.add("sigma", "Augmentation sigma (paper Table 6)", rows);
}

// Reference dropout (the full scale's recipe): chosen on a development world, never on a reported
// one. Each row also gives < 10 %, Abs Rel and RMSE of the validation targets with their frames'
// references removed: a frame whose every vehicle is beyond LiDAR's range has none, and few
// worlds have enough such frames to measure.
void table_dropout(const Split& d, const Scale& all, Report& rep) {
    std::vector<Frame> without = d.val;
    for (Frame& f : without) f.references.clear();
    std::vector<Row> rows;
    const auto add = [&]<class Est>(const std::string& name) {
        for (double p : {0.0, 0.25, 0.5}) {
            Scale s = all.in("dropout");
            s.reference_dropout = p;
            const std::string of = ", reference dropout " + std::to_string(p).substr(0, 4);
            train::TrainReport report;
            auto est = train_model<Est>(name + of, d.train, s, {.sigma = s.sigma}, 1, report);
            Row r = evaluate_row(name + of, *est, d, {}, report.seconds);
            r.extra["reference_dropout"] = p;
            const eval::Metrics& m = eval::evaluate(*est, without, 8, world_bins).metrics;
            r.extra["without_references"] = m;  // the metrics schema
            const eval::Metrics& v = r.ev.metrics;
            std::fprintf(stderr,
                         "dropout: %s: < 10 %% %.1f, Abs Rel %.1f %%, RMSE %.2f m; references removed: < 10 %% %.1f, "
                         "Abs Rel %.1f %%, RMSE %.2f m\n",
                         (name + of).c_str(), 100 * v.lt10, 100 * v.abs_rel, v.rmse, 100 * m.lt10, 100 * m.abs_rel, m.rmse);
            rows.push_back(std::move(r));
        }
    };
    add.template operator()<R4D_Geometry>("R4D, geometry only (ratio pairs)");
    add.template operator()<R4D_GeometryGeo>("R4D, geometry only (paper pairs)");
    add.template operator()<R4D>("R4D");
    rep.add("dropout", "Reference dropout", rows);
}

void table_per_range(const Split& d, const Scale& all, Report& rep, const fs::path& out) {
    const Scale s = all.in("per-range");
    std::vector<Row> rows;
    run_fp32_and_bf16<Zhu>(rows, "Zhu", d, s, {});
    run_fp32_and_bf16<Zhu>(rows, "Zhu + LiDAR", d, s, {.in_channels = 4});
    rows.push_back(run<R4D>("R4D", d, s, {.sigma = s.sigma}));
    std::vector<figures::RangeSeries> series;
    for (const Row& r : rows) series.push_back({r.name, r.ev.by_distance});
    figures::per_range_chart(series, out / "per_range.svg");
    rep.add("per_range", "Per-range (paper Figure 5; chart: per_range.svg)", rows);
}

void table_attention(const Split& d, const Scale& all, Report& rep, const fs::path& out) {
    const Scale s = all.in("attention");
    train::TrainReport report;
    auto r4d = train_model<R4D>("R4D", d.train, s, {.sigma = s.sigma}, 1, report);
    for (std::size_t i = 0; i < d.val.size() && i < 3; ++i)
        figures::frame_picture(d.val[i], r4d->predict(d.val[i]), out / ("frame_" + std::to_string(i) + ".png"));
    best_and_worst_picture(*r4d, d.val, out / "attention_best_worst.png");
    rep.add("attention", "Attention pictures (paper Figure 8: attention_*.png)", {evaluate_row("R4D", *r4d, d, {}, report.seconds)});
}

// Table 5: trained on day frames only (once per model), evaluated on day, dawn/dusk and night.
void table_ood(const fs::path& worlds, const Scale& all, Report& rep) {
    const Scale s = all.in("ood");
    const fs::path day = worlds / "day";
    ensure_world(day, world_settings(s, sim::Lighting::day), 11, s.frames);
    const Split train = load_world(day);
    std::vector<std::pair<std::string, std::vector<Frame>>> domains{{"day", train.val}};
    for (const auto& [name, lighting] : {std::pair{"dawn_dusk", sim::Lighting::dawn_dusk}, {"night", sim::Lighting::night}}) {
        const fs::path root = worlds / name;
        ensure_world(root, world_settings(s, lighting), 12, std::max(20, s.frames / 4));
        domains.emplace_back(name, load(root, "trainval"));
    }
    train::TrainReport zhu_report, r4d_report;
    auto zhu = train_model<Zhu>("Zhu, day", train.train, s, {}, 1, zhu_report);
    auto r4d = train_model<R4D>("R4D, day", train.train, s, {.sigma = s.sigma}, 1, r4d_report);
    std::vector<Row> rows;
    for (const auto& [name, frames] : domains) {
        rows.push_back({"Zhu, " + name, eval::evaluate(*zhu, frames, 8, world_bins), zhu_report.seconds});
        rows.push_back({"R4D, " + name, eval::evaluate(*r4d, frames, 8, world_bins), r4d_report.seconds});
    }
    rep.add("ood", "Trained on day, evaluated per lighting (paper Table 5)", rows);
}

// r4d's own: trained on one camera (focal length, mounting height), evaluated on another.
void table_camera(const fs::path& worlds, const Scale& all, Report& rep) {
    const Scale s = all.in("camera");
    sim::WorldSettings a = world_settings(s, sim::Lighting::mixed), b = a;
    a.focal_scale = {0.52, 0.55};
    a.camera_height = {1.3, 1.45};
    b.focal_scale = {0.61, 0.64};
    b.camera_height = {1.75, 1.9};
    ensure_world(worlds / "camera_a", a, 21, s.frames);
    ensure_world(worlds / "camera_b", b, 22, std::max(20, s.frames / 4));
    const Split d{load(worlds / "camera_a", "trainval"), load(worlds / "camera_b", "trainval")};
    rep.add("camera", "Trained on camera A, evaluated on camera B (r4d's own)",
            {run<Zhu>("Zhu", d, s, {}), run<R4D>("R4D", d, s, {.sigma = s.sigma})});
}

// r4d's own: an uncertainty head (LaplaceHead) on image R4D and on geometry-only R4D. Each trains
// on four fifths of the training frames; its spread is calibrated (eval::calibrate_spread) on
// the last fifth, which it never trained on, where the fixed-percentage baseline is fitted too; it is reported on the validation split as it is,
// with every reference removed, on a night world and on a camera the world never had (longer
// lens, higher mount), and per distance. Chart: calibration.svg (expected against observed
// coverage).
void table_uncertainty(const Split& d, const Scale& all, Report& rep, const fs::path& out) {
    const Scale s = all.in("uncertainty");
    const auto held = static_cast<std::ptrdiff_t>(d.train.size() / 5);
    const std::vector<Frame> fit(d.train.begin(), d.train.end() - held), calibration(d.train.end() - held, d.train.end());
    std::vector<std::pair<std::string, std::vector<Frame>>> conditions{{"validation", d.val}, {"no references", d.val}};
    for (Frame& f : conditions[1].second) f.references.clear();
    const fs::path night = out / "worlds" / "night", camera = out / "worlds" / "camera_new";
    ensure_world(night, world_settings(s, sim::Lighting::night), 12, std::max(20, s.frames / 4));
    sim::WorldSettings new_camera = world_settings(s, sim::Lighting::mixed);
    new_camera.focal_scale = {0.70, 0.74};  // the world's cameras: 0.52-0.64
    new_camera.camera_height = {2.1, 2.3};  // the world's: 1.3-1.9 m
    ensure_world(camera, new_camera, 23, std::max(20, s.frames / 4));
    conditions.emplace_back("night", load(night, "trainval"));
    conditions.emplace_back("new camera", load(camera, "trainval"));

    std::vector<Row> rows;
    std::vector<IntervalLine> lines, by_distance;
    std::vector<figures::CoverageSeries> series;
    std::string calibration_md;
    const auto add = [&]<class Est>(const std::string& name) {
        train::TrainReport report;
        auto est = train_model<Est>(name, fit, s, {.sigma = s.sigma}, 1, report);
        // The raw spreads first; then calibrated on the held-out fifth, where the fixed-percentage
        // baseline is fitted too.
        std::vector<std::vector<Spread>> raw;
        for (const auto& [condition, frames] : conditions) raw.push_back(eval::evaluate(*est, frames, 8, world_bins).spreads);
        const eval::Evaluation held = eval::evaluate(*est, std::span<const Frame>(calibration));
        const eval::FixedPercentage baseline = eval::fit_fixed_percentage(held.predictions, held.ground_truths);
        const SpreadCalibration c = eval::calibrate_spread(*est, std::span<const Frame>(calibration));
        std::fprintf(stderr, "uncertainty: %s: spread calibrated on %zu frames: %s\n", name.c_str(), calibration.size(),
                     eval::describe(c).c_str());
        calibration_md += "Calibration of " + name + ": " + eval::describe(c) + "; fixed percentage k = " +
                          std::to_string(baseline.half80) + " (80 %), " + std::to_string(baseline.half90) + " (90 %)\n\n";
        for (std::size_t k = 0; k < conditions.size(); ++k) {
            const auto& [condition, frames] = conditions[k];
            Row r{name + ", " + condition, eval::evaluate(*est, frames, 8, world_bins), report.seconds};
            r.extra["calibration"] = json(c);
            const auto& e = r.ev;
            IntervalPool pool;
            pool.add(e, raw[k], baseline);
            auto l = interval_lines(name, condition, pool);
            lines.insert(lines.end(), l.begin(), l.end());
            if (condition == "validation") {
                auto b = interval_lines(name, "", pool, world_bins);
                by_distance.insert(by_distance.end(), b.begin(), b.end());
                series.push_back({name, e.intervals->curve});
            }
            rows.push_back(std::move(r));
        }
    };
    add.template operator()<models::ImageR4DLaplace>("R4D + LaplaceHead");
    add.template operator()<models::GeometryR4DLaplace>("R4D, geometry only + LaplaceHead");
    figures::calibration_chart(series, out / "calibration.svg");
    rep.add("uncertainty", "Uncertainty head: the metrics per condition", rows);
    rep.fields["intervals"] = interval_lines_json(lines);
    rep.fields["intervals_by_distance"] = interval_lines_json(by_distance);
    const std::string md = interval_markdown("Uncertainty head: intervals per condition (calibration chart: calibration.svg)", lines) +
                           interval_markdown("Uncertainty head: intervals per true distance (validation split)", by_distance) +
                           calibration_md;
    rep.markdown += md;
    std::cout << md << std::flush;
    rep.write();
}

// ---- temporal references (issue 32) -----------------------------------------------------------
// Geometry R4D with the track's own past as references (models.hpp).
using TemporalR4D = models::GeometryTemporalR4D;
using TemporalLaplace = models::GeometryTemporalR4DLaplace;

// What a target's track holds of its past: a LiDAR measurement (within TrackHistory's reach), an
// earlier frame as a target without one, or nothing (its first frame as a target).
enum class Past { measured, seen, fresh };
constexpr const char* past_names[] = {"track measured by LiDAR", "track seen, never measured", "new track"};

std::vector<Past> target_pasts(const std::vector<Frame>& frames) {
    std::map<std::string, std::set<int>> seen;  // per sequence: tracks already seen as targets
    std::vector<Past> out;
    for (const Frame& f : frames) {
        auto& tracks = seen[f.id.substr(0, f.id.rfind('/'))];
        for (const Target& t : f.targets) {
            const bool measured = std::any_of(f.references.begin(), f.references.end(), [&](const Reference& r) {
                return r.past && r.past->measured && r.past->track == t.track;
            });
            out.push_back(measured ? Past::measured : tracks.count(t.track) ? Past::seen : Past::fresh);
            tracks.insert(t.track);
        }
    }
    return out;
}

// A row of the targets of one condition (all of them without one).
Row past_row(const std::string& name, const eval::Evaluation& all, const std::vector<Past>& pasts, std::optional<Past> which,
             double seconds) {
    eval::Evaluation e;
    for (std::size_t i = 0; i < all.predictions.size(); ++i)
        if (!which || pasts[i] == *which) {
            e.predictions.push_back(all.predictions[i]), e.ground_truths.push_back(all.ground_truths[i]);
            if (!all.spreads.empty()) e.spreads.push_back(all.spreads[i]);
        }
    if (e.predictions.empty()) return {};
    e.metrics = eval::compute_metrics(e.predictions, e.ground_truths);
    e.by_distance = eval::metrics_by_distance(e.predictions, e.ground_truths, world_bins);
    Row r{name + ", " + (which ? past_names[int(*which)] : "all targets"), e, seconds};
    r.extra["targets"] = e.predictions.size();
    if (!e.spreads.empty()) {  // an uncertainty head's: its 90 % intervals
        const eval::IntervalMetrics m = eval::interval_metrics(e.predictions, e.ground_truths, e.spreads);
        r.extra["coverage90"] = m.coverage90, r.extra["score90_m"] = m.score90;
    }
    return r;
}

// Tracks over time (tracks.svg): the two val tracks that went farthest with a LiDAR measurement in
// their past (of those measured for 2 s or more) and the never-measured track with most frames,
// each with the methods' estimates.
// `intervals` (an evaluation with spreads, of the same targets) gives the band of 90 % intervals.
void track_picture(const std::vector<data::Sequence>& drives, const std::vector<Frame>& frames,
                   const std::vector<Past>& pasts, const std::vector<std::pair<std::string, const eval::Evaluation*>>& methods,
                   const std::pair<std::string, const eval::Evaluation*>& intervals, double rate, double lidar_range,
                   const fs::path& path) {
    struct Track {
        std::string sequence;
        int id = 0, measured = 0;
        double farthest_measured = 0;  // the largest true distance of a frame with a measured past
        std::vector<std::size_t> targets;  // indices into the evaluations, in time order
        std::vector<double> time;
    };
    std::map<std::pair<std::string, int>, Track> tracks;
    std::size_t i = 0;
    for (const Frame& f : frames) {
        const std::string sequence = f.id.substr(0, f.id.rfind('/'));
        const double time = std::stoi(f.id.substr(f.id.rfind('/') + 1)) / rate;
        for (const Target& t : f.targets) {
            Track& k = tracks[{sequence, t.track}];
            k.sequence = sequence, k.id = t.track;
            k.targets.push_back(i), k.time.push_back(time);
            if (pasts[i] == Past::measured) ++k.measured, k.farthest_measured = std::max(k.farthest_measured, *t.distance);
            ++i;
        }
    }
    std::vector<const Track*> measured, never;
    for (const auto& [key, k] : tracks)
        if (k.measured == 0) never.push_back(&k);
        else if (k.measured >= 2 * rate) measured.push_back(&k);
    const auto by = [](auto count) {
        return [count](const Track* a, const Track* b) { return count(a) > count(b); };
    };
    std::stable_sort(measured.begin(), measured.end(), by([](const Track* k) { return k->farthest_measured; }));
    std::stable_sort(never.begin(), never.end(), by([](const Track* k) { return k->targets.size(); }));
    std::vector<const Track*> chosen(measured.begin(), measured.begin() + std::min<std::size_t>(2, measured.size()));
    if (!never.empty()) chosen.push_back(never.front());
    if (chosen.empty()) return;
    std::vector<figures::TrackPanel> panels;
    for (const Track* k : chosen) {
        figures::TrackPanel p;
        p.title = "drive " + k->sequence + ", track " + std::to_string(k->id) +
                  (k->measured > 0 ? " (measured earlier)" : " (never measured)");
        p.time = k->time;
        p.lidar_range = lidar_range;
        for (std::size_t t : k->targets) p.truth.push_back(methods.front().second->ground_truths[t]);
        p.interval_name = intervals.first;
        for (std::size_t t : k->targets) {
            const double d = intervals.second->predictions[t];
            const Interval i = spread_interval(d, intervals.second->spreads.at(t), 0.9);
            p.interval.emplace_back(i.low, i.high);
        }
        for (const auto& [name, e] : methods) {
            std::vector<double> v;
            for (std::size_t t : k->targets) v.push_back(e->predictions[t]);
            p.estimates.emplace_back(name, std::move(v));
        }
        for (const data::Sequence& q : drives)
            if (q.id == k->sequence)
                for (const data::TrackingFrame& f : q.frames)
                    for (const auto& d : f.lidar)
                        if (d.track_id == k->id) p.lidar.emplace_back(f.index / rate, d.object.distance());
        panels.push_back(std::move(p));
    }
    figures::track_chart(panels, path);
}

void ensure_sequence_world(const fs::path& root, const sim::WorldSettings& settings, const sim::SequenceSettings& timing,
                           std::uint64_t seed, int sequences) {
    if (fs::is_regular_file(root / "world.json")) {
        const json w = json::parse(io::read_file(root / "world.json", "world description"));
        if (w.value("seed", std::uint64_t(0)) == seed && w.contains("sequences") &&
            w["sequences"].value("count", 0) == sequences && w["sequences"].value("length_s", 0.0) == timing.length &&
            w["settings"] == sim::to_json(settings))
            return;
    }
    std::fprintf(stderr, "writing synthetic drives %s (%d sequences of %g s)\n", root.string().c_str(), sequences,
                 timing.length);
    sim::write_sequences(root, settings, timing, seed, sequences, 0.25);
}

// The rows of one evaluation index the targets of another (pasts, the picture): the same frames
// in the same order.
void require_same_frames(const std::vector<Frame>& a, const std::vector<Frame>& b) {
    require(a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](const Frame& x, const Frame& y) {
                return x.id == y.id && x.targets.size() == y.targets.size();
            }),
            "sim --table temporal", "two evaluations of the val drives see different frames");
}

// Per box condition: single-frame DisNet and R4D, DisNet smoothed along each track, the size-ratio
// rule from the track's last LiDAR measurement, temporal R4D; then the temporal models on val
// tracks with id switches. Every model trains on the train drives with the same boxes.
void table_temporal(const fs::path& out, const Scale& all, Report& rep, std::uint64_t seed) {
    const Scale s = all.in("temporal");
    const fs::path worlds = out / "worlds";
    // No distance augmentation for the R4D models, chosen on the development drives (seed 1): there
    // sigma 200 m took temporal R4D's measured tracks from 1.4 to 2.0 % Abs Rel, and single-frame
    // R4D was level on exact boxes and 0.1 points worse on noisy ones.
    const double sigma = 0;
    const sim::WorldSettings w = world_settings(s, sim::Lighting::mixed);
    const sim::SequenceSettings timing{s.quick() ? 10.0 : 20.0, 10};
    const int sequences = s.quick() ? 8 : s.name == "full" ? 100 : 40;
    const fs::path root = worlds / ("drives_" + std::to_string(seed));
    ensure_sequence_world(root, w, timing, seed, sequences);
    rep.fields["temporal_world"] = json::parse(io::read_file(root / "world.json", "world description"))["statistics"];
    rep.fields["temporal_world"]["root"] = root.string();
    const auto train_drives = data::read_sequences(root, "train"), val_drives = data::read_sequences(root, "val");
    const auto frames_of = [](const std::vector<data::Sequence>& drives, const data::SequenceFrameOptions& o) {
        return data::sequence_frames(std::span<const data::Sequence>(drives), o);
    };
    std::vector<Row> rows;
    for (const double noise : {0.0, 0.05}) {
        const std::string boxes = noise > 0 ? "boxes +-5 %" : "exact boxes";
        data::SequenceFrameOptions with_past, single;
        with_past.box_noise = single.box_noise = noise;
        single.history.reset();
        const Split temporal{frames_of(train_drives, with_past), frames_of(val_drives, with_past)};
        const Split one_frame{frames_of(train_drives, single), frames_of(val_drives, single)};
        const auto pasts = target_pasts(temporal.val);
        const auto add = [&](const std::string& name, const eval::Evaluation& e, double seconds) {
            rows.push_back(past_row(name + " (" + boxes + ")", e, pasts, std::nullopt, seconds));
            for (Past p : {Past::measured, Past::seen, Past::fresh})
                if (Row r = past_row(name + " (" + boxes + ")", e, pasts, p, seconds); !r.name.empty()) rows.push_back(r);
        };
        const auto timed_baseline = [&](auto model, const Split& d) {
            const auto t0 = std::chrono::steady_clock::now();
            model.fit(d.train);
            const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            return std::pair{eval::evaluate(model, d.val, 8, world_bins), seconds};
        };
        const auto [disnet, disnet_s] = timed_baseline(baselines::DisNet{}, one_frame);
        add("DisNet, single frame", disnet, disnet_s);
        // The Kalman filter is fitted once; each evaluation below starts its tracks afresh.
        baselines::KalmanSmoothed<baselines::DisNet> kalman(baselines::DisNet(), {.rate = timing.rate});
        const auto k0 = std::chrono::steady_clock::now();
        kalman.fit(temporal.train);
        const double kalman_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - k0).count();
        add("DisNet + Kalman filter along the track", eval::evaluate(kalman, temporal.val, 8, world_bins), kalman_s);
        const auto [rule, rule_s] = timed_baseline(baselines::SizeRatioRule<baselines::DisNet>{}, temporal);
        add("size-ratio rule from the last LiDAR measurement (else DisNet)", rule, rule_s);
        train::TrainReport single_report, temporal_report;
        auto single_r4d = train_model<R4D_Geometry>("R4D single frame, " + boxes, one_frame.train, s, {.sigma = sigma}, 1, single_report);
        const eval::Evaluation single_eval = eval::evaluate(*single_r4d, one_frame.val, 8, world_bins);
        add("R4D, single frame", single_eval, single_report.seconds);
        auto temporal_r4d = train_model<TemporalR4D>("temporal R4D, " + boxes, temporal.train, s, {.sigma = sigma}, 1, temporal_report);
        const eval::Evaluation temporal_eval = eval::evaluate(*temporal_r4d, temporal.val, 8, world_bins);
        add("R4D, temporal", temporal_eval, temporal_report.seconds);
        // With its own latest estimate as a reference too, streamed. It trains on the train drives
        // as streamed by temporal R4D models that did not train on them (each half of the drives
        // streamed by the model of the other half), and streams the val drives itself.
        const StreamOptions own{.history = TrackHistoryOptions{}, .own_estimates = true};
        const auto streamed = [&](const auto& model, const std::vector<data::Sequence>& drives, const data::SequenceFrameOptions& o) {
            return run_stream(model, std::span<const data::Sequence>(drives), o, own);
        };
        // A model that takes its own estimates, trained on `drives` as streamed by two models of the
        // other half of them; `seconds` gets the three trainings' time.
        const auto train_streaming = [&]<class Est>(const std::string& name, const std::vector<data::Sequence>& drives,
                                                    double& seconds) {
            const std::vector<Frame> frames =
                streamed_training_frames(drives, with_past, own, [&, half = 0](std::vector<Frame> fit) mutable {
                    train::TrainReport r;
                    auto m = train_model<Est>(name + " on half " + std::to_string(half++) + ", " + boxes, fit, s,
                                              {.sigma = sigma}, 1, r);
                    seconds += r.seconds;
                    return m;
                });
            train::TrainReport r;
            auto m = train_model<Est>(name + " with estimates, " + boxes, frames, s, {.sigma = sigma}, 1, r);
            seconds += r.seconds;
            return m;
        };
        double estimates_s = 0;
        auto estimates_r4d = train_streaming.template operator()<TemporalR4D>("temporal R4D", train_drives, estimates_s);
        const std::vector<Frame> val_streamed = streamed(*estimates_r4d, val_drives, with_past);
        require_same_frames(val_streamed, temporal.val);
        const eval::Evaluation estimates_eval = eval::evaluate(*estimates_r4d, val_streamed, 8, world_bins);
        add("R4D, temporal with its own estimates (streamed)", estimates_eval, estimates_s);
        // The same with the uncertainty head (geometry-temporal-laplace), for intervals: trained the
        // same way on four fifths of the train drives, its spread calibrated on the last fifth as
        // it streams them (eval::calibrate_spread; its estimates carry the raw spread, which the
        // calibration leaves as it is), then streaming val.
        const auto held = static_cast<std::ptrdiff_t>(train_drives.size() / 5);
        const std::vector<data::Sequence> fit_drives(train_drives.begin(), train_drives.end() - held),
            calibration_drives(train_drives.end() - held, train_drives.end());
        double laplace_s = 0;
        auto laplace = train_streaming.template operator()<TemporalLaplace>("temporal R4D-Laplace", fit_drives, laplace_s);
        const std::vector<Frame> calibration_streamed = streamed(*laplace, calibration_drives, with_past);
        const SpreadCalibration calibration = eval::calibrate_spread(*laplace, std::span<const Frame>(calibration_streamed));
        std::fprintf(stderr, "temporal: R4D-Laplace, %s: spread calibrated on %zu frames of %zu drives: %s\n", boxes.c_str(),
                     calibration_streamed.size(), calibration_drives.size(), eval::describe(calibration).c_str());
        const std::vector<Frame> laplace_val = streamed(*laplace, val_drives, with_past);
        require_same_frames(laplace_val, temporal.val);
        const eval::Evaluation laplace_eval = eval::evaluate(*laplace, laplace_val, 8, world_bins);
        add("R4D-Laplace, temporal with its own estimates (streamed; 4/5 of the train drives)", laplace_eval, laplace_s);
        if (noise == 0) {
            require_same_frames(one_frame.val, temporal.val);
            track_picture(val_drives, temporal.val, pasts,
                          {{"single-frame R4D", &single_eval},
                           {"size-ratio rule", &rule},
                           {"temporal R4D", &temporal_eval},
                           {"temporal R4D, own estimates", &estimates_eval}},
                          {"90 % interval (temporal R4D-Laplace, own estimates)", &laplace_eval}, timing.rate,
                          w.lidar_range, out / "tracks.svg");
        }
        // A tracker's id switches on the val drives (the models trained on the perfect tracks).
        for (const double switches : {0.05, 0.2}) {
            data::SequenceFrameOptions o = with_past;
            o.tracker = {.id_switch = switches, .fragment = 0, .missed = 0, .seed = 17};
            const std::vector<Frame> val = frames_of(val_drives, o);
            char tag[64];
            std::snprintf(tag, sizeof tag, " (%s, %g %% id switches)", boxes.c_str(), 100 * switches);
            const std::vector<Past> p = target_pasts(val);
            rows.push_back(past_row(std::string("R4D, temporal") + tag, eval::evaluate(*temporal_r4d, val, 8, world_bins), p,
                                    std::nullopt, temporal_report.seconds));
            rows.push_back(past_row(std::string("R4D, temporal with its own estimates (streamed)") + tag,
                                    eval::evaluate(*estimates_r4d, streamed(*estimates_r4d, val_drives, o), 8, world_bins), p,
                                    std::nullopt, estimates_s));
            kalman.reset();
            rows.push_back(past_row(std::string("DisNet + Kalman filter") + tag, eval::evaluate(kalman, val, 8, world_bins), p,
                                    std::nullopt, kalman_s));
        }
    }
    rep.add("temporal", "Temporal references: the track's own past (issue 32)", rows);
}

}  // namespace

int sim_tables(const Args& a) {
    const fs::path out = a.get("--out");
    const Scale s = scale(a, out);
    // The full scale writes its own world unless --root names one. The temporal, ood and camera
    // tables write worlds of their own: alone they need no --root.
    fs::path root;
    if (s.name == "full" && !a.has("--root")) root = out / "world";
    else if (a.has("--root")) root = a.get("--root");
    // One table, a comma-separated list of tables, or all.
    const std::string table = a.get("--table");
    static const std::vector<std::string> names{"main", "sources", "learning", "embeddings", "relative", "refs",
                                                "ood", "sigma", "camera", "per-range", "attention", "dropout",
                                                "uncertainty", "temporal"};
    std::vector<std::string> chosen;
    for (std::size_t b = 0; b <= table.size();) {
        const std::size_t e = std::min(table.find(',', b), table.size());
        const std::string t = table.substr(b, e - b);
        if (t != "all" && std::find(names.begin(), names.end(), t) == names.end())
            throw UsageError{"unknown table '" + t + "'"};
        chosen.push_back(t);
        b = e + 1;
    }
    const auto wants = [&](const char* t) {
        return std::find(chosen.begin(), chosen.end(), "all") != chosen.end() ||
               std::find(chosen.begin(), chosen.end(), t) != chosen.end();
    };
    Report rep{out};
    rep.fields["scale"] = {{"name", s.name}, {"epochs", s.epochs}, {"world", root.string()}, {"main_seed", s.seed}};
    // --box-noise: detector-like boxes, every target and reference box of both splits jittered
    // once (core/box_noise.hpp), as in the KITTI run.
    const double box_noise = a.number("--box-noise", 0);
    check_box_noise_fraction(box_noise);
    rep.fields["box_noise"] = box_noise;
    std::optional<Split> d;
    const auto data = [&]() -> const Split& {
        if (!d) {
            if (root.empty()) throw UsageError{"sim needs --root DIR (the world) for these tables"};
            if (s.name == "full" && !a.has("--root")) ensure_world(root, world_settings(s, sim::Lighting::mixed), 6, s.frames);
            d = load_world(root);
            apply_box_noise(d->train, box_noise, 0xb0c5ULL);
            apply_box_noise(d->val, box_noise, 0xe7a1ULL);
        }
        return *d;
    };
    const auto t0 = std::chrono::steady_clock::now();
    if (wants("main")) table_main(data(), s, rep, out, !wants("attention"));
    if (wants("sources")) table_sources(data(), s, rep);
    if (wants("learning")) table_learning(data(), s, rep);
    if (wants("embeddings")) table_embeddings(data(), s, rep);
    if (wants("relative")) table_relative(data(), s, rep);
    if (wants("refs")) table_refs(data(), s, rep);
    if (wants("sigma")) table_sigma(data(), s, rep);
    if (wants("dropout")) table_dropout(data(), s, rep);
    if (wants("per-range")) table_per_range(data(), s, rep, out);
    if (wants("attention")) table_attention(data(), s, rep, out);
    if (wants("ood")) table_ood(out / "worlds", s, rep);
    if (wants("camera")) table_camera(out / "worlds", s, rep);
    if (wants("uncertainty")) table_uncertainty(data(), s, rep, out);
    if (wants("temporal")) table_temporal(out, s, rep, a.integer<std::uint64_t>("--drive-seed", 2040));
    finish(rep, t0);
    return 0;
}

}  // namespace reproduce
