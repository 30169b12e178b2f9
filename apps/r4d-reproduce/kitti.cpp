// r4d-reproduce kitti: the geometry-only comparison on real KITTI labels, over drive-disjoint folds.
#include <fstream>
#include <iomanip>

#include "reproduce.hpp"

namespace reproduce {

int kitti_table(const Args& a) {
    const fs::path out = a.get("--out");
    experiments::KittiGeometryOptions opt;
    opt.root = a.get("--root");
    if (a.has("--train-split") || a.has("--eval-split")) {
        if (a.has("--folds")) throw a.error("--folds or --train-split/--eval-split, not both");
        opt.folds.clear();
        opt.train_split = a.get("--train-split");
        opt.eval_split = a.get("--eval-split");
    } else {
        // The fold files of a folder, fold_0.txt, fold_1.txt, ... (as r4d-kitti splits writes them).
        const fs::path dir = a.get("--folds", "tools/kitti_splits");
        opt.folds.clear();
        for (int k = 0; fs::is_regular_file(dir / ("fold_" + std::to_string(k) + ".txt")); ++k)
            opt.folds.push_back((dir / ("fold_" + std::to_string(k) + ".txt")).string());
        if (opt.folds.size() < 2)
            throw a.error("--folds: '" + dir.string() + "' holds fewer than two fold_K.txt files");
    }
    opt.quick = a.on("--quick") || a.get("--scale", "standard") == "quick";
    opt.log = [](const std::string& line) { std::fprintf(stderr, "kitti: %s\n", line.c_str()); };
    opt.box_noise = a.number("--box-noise", 0);
    if (const std::string v = a.get("--baseline-training", "long-range"); v == "all-distances")
        opt.baseline_training = experiments::BaselineTraining::all_distances;
    else if (v != "long-range")
        throw UsageError{"--baseline-training is long-range or all-distances, got '" + v + "'"};
    if (const std::string v = a.get("--svr", "tuned"); v == "libsvm-defaults")
        opt.svr_setup = experiments::SvrSetup::libsvm_defaults;
    else if (v != "tuned")
        throw UsageError{"--svr is tuned or libsvm-defaults, got '" + v + "'"};
    if (a.has("--methods")) opt.methods = a.list("--methods");
    const auto t0 = std::chrono::steady_clock::now();
    const auto result = experiments::compare_kitti_geometry(opt);
    Report rep{out};
    rep.fields["box_noise"] = experiments::box_noise_json(result);
    rep.fields["summary"] = result.summary;  // eval::MetricsSummary: name, folds, mean, sd
    json memoriser = json::array();
    for (std::size_t k = 0; k < result.folds.size(); ++k) {
        const auto& fold = result.folds[k];
        // How detector-like the boxes were: KITTI counts a car detection correct from IoU 0.7.
        const auto& ov = fold.eval_overlap;
        char line[512];
        std::snprintf(line, sizeof line,
                      "Eval split %s: %zu train frames (%zu targets), %zu eval frames (%zu targets); leak check: a "
                      "1-nearest-neighbour memoriser scores %.1f %% < 10 %%; box noise %g of the box side: eval "
                      "target boxes at mean IoU %.3f with their labels, %.1f %% at IoU >= %g",
                      fold.eval_split.c_str(), fold.train_frames, fold.train_targets, fold.eval_frames,
                      fold.eval_targets, 100 * fold.memoriser_lt10, result.box_noise, ov.mean_iou,
                      100 * ov.share_at_threshold, ov.threshold);
        std::fprintf(stderr, "kitti: %s\n", line);
        rep.markdown += std::string(line) + ".\n\n";
        memoriser.push_back({{"eval_split", fold.eval_split}, {"memoriser_lt10", fold.memoriser_lt10}});
        std::vector<Row> rows;
        std::string chosen;
        for (const auto& m : fold.methods) {
            Row r{m.name, m.evaluation, m.train_seconds};
            const json row = m;  // the method row with "setting" and "selection"
            r.extra["setting"] = row.at("setting");
            r.extra["selection"] = row.at("selection");
            chosen += (chosen.empty() ? "" : "; ") + m.name + ": " + m.setting;
            rows.push_back(std::move(r));
        }
        rep.markdown += "Chosen on the inner validation fold: " + chosen + ".\n\n";
        rep.add(result.folds.size() == 1 ? "kitti" : "kitti_fold_" + std::to_string(k),
                "Real KITTI labels, pseudo long-range, geometry only: evaluated on " + fold.eval_split, rows);
    }
    rep.fields["leak_check"] = memoriser;
    std::string table = eval::markdown_summary("Real KITTI labels, pseudo long-range, geometry only: mean +- sd over " +
                                                   std::to_string(result.folds.size()) + " fold(s)",
                                               result.summary);
    // The uncertainty head's intervals, pooled over the folds (every fold's targets once, each
    // predicted by the model that did not train on it, its spread calibrated on that model's
    // inner validation fold, where the fixed-percentage baseline is fitted too). KITTI has one
    // camera and daylight only: no night or camera rows.
    std::vector<IntervalLine> lines, by_distance;
    json calibrations = json::array();
    std::string calibration_md;
    for (std::size_t m = 0; m < opt.methods.size(); ++m) {
        IntervalPool with, without;
        // Every target's prediction, truth and raw spread, of the out-of-fold pool each fold's
        // calibration was fitted on and of the fold reported: the input of tools/calibration_study.py.
        std::ofstream csv;
        for (const auto& fold : result.folds) {
            const auto& r = fold.methods[m];
            if (!r.evaluation.intervals) continue;
            if (!csv.is_open()) {
                const fs::path path = out / ("intervals_" + r.name + ".csv");
                csv.open(path);
                require(csv.good(), path.string(), "cannot write");
                csv << "eval_split,set,prediction,truth,raw_below,raw_above\n" << std::setprecision(9);
            }
            const auto rows = [&](const char* set, std::span<const double> p, std::span<const double> t,
                                  std::span<const Spread> raw) {
                for (std::size_t i = 0; i < p.size(); ++i)
                    csv << fold.eval_split << ',' << set << ',' << p[i] << ',' << t[i] << ',' << raw[i].below << ','
                        << raw[i].above << '\n';
            };
            rows("calibration", r.calibration_pool.predictions, r.calibration_pool.truths, r.calibration_pool.raw);
            rows("evaluation", r.evaluation.predictions, r.evaluation.ground_truths, r.raw_spreads);
            with.add(r.evaluation, r.raw_spreads, r.baseline);
            without.add(*r.without_references, r.raw_spreads_without_references, r.baseline);
            calibrations.push_back({{"model", r.name}, {"eval_split", fold.eval_split},
                                    {"calibration", json(r.calibration)},
                                    {"fixed_percentage", {{"half80", r.baseline.half80}, {"half90", r.baseline.half90}}}});
            calibration_md += "- " + r.name + ", " + fold.eval_split + ": " + eval::describe(r.calibration) +
                              "; fixed percentage k = " + std::to_string(r.baseline.half80) + " (80 %), " +
                              std::to_string(r.baseline.half90) + " (90 %)\n";
        }
        if (with.predictions.empty()) continue;
        const std::string& name = opt.methods[m];
        const auto add = [&](std::vector<IntervalLine>& to, const std::string& condition, const IntervalPool& p,
                             const std::vector<double>& bins = {}) {
            const auto l = interval_lines(name, condition, p, bins);
            to.insert(to.end(), l.begin(), l.end());
        };
        add(lines, "pseudo long-range targets", with);
        add(lines, "no references", without);
        add(by_distance, "", with, eval::default_bin_edges());
    }
    if (!lines.empty()) {
        rep.fields["intervals"] = interval_lines_json(lines);
        rep.fields["intervals_by_distance"] = interval_lines_json(by_distance);
        rep.fields["calibrations"] = calibrations;
        table += interval_markdown("Uncertainty head on KITTI: intervals pooled over the folds", lines) +
                 interval_markdown("Uncertainty head on KITTI: intervals per true distance, pooled over the folds", by_distance) +
                 "Each fold's calibration (fitted on out-of-fold predictions of its four training folds):\n\n" + calibration_md + "\n";
        std::vector<figures::CoverageSeries> series;
        series.push_back({lines.front().model, lines.front().calibrated.curve});
        figures::calibration_chart(series, out / "calibration.svg");
    }
    std::cout << table;
    rep.markdown += table;
    finish(rep, t0);
    return 0;
}

}  // namespace reproduce
