// r4d-reproduce: the paper's tables, by training, on the synthetic world and on real KITTI labels.
//
//   r4d-reproduce demo [--out DIR] [--quick] [--resume]
//   r4d-reproduce sim [--root DIR] --table NAME --out DIR [--scale quick|standard|full]
//       [--reference-dropout P] [--box-noise F] [--resume]
//   r4d-reproduce kitti --root DIR [--folds DIR | --train-split A --eval-split B] --out DIR [--quick]
//       [--box-noise F] [--baseline-training long-range|all-distances] [--svr tuned|libsvm-defaults]
//       [--methods SVR,DisNet,R4D-NA,R4D,R4D-Laplace]
//
// Every run writes results.json (one entry per method in the metrics schema of docs/data.md,
// "Metrics files": name, count, lt5, lt10, lt15, abs_rel, sq_rel, rmse, rmse_log, by_distance,
// intervals, seconds_per_target, train_seconds) and results.md into --out.
// See docs/results.md for the tables this produced and the commands.
//
// The jobs: demo.cpp, sim_tables.cpp, kitti.cpp; what they share: reproduce.hpp; the arguments: args.hpp.
#include "reproduce.hpp"

#include "args.hpp"

int main(int argc, char** argv) {
    using namespace reproduce;
    return tool::run("r4d-reproduce", [&] {
        const Args a = tool::args::parse(arguments(), argc, argv);
        if (a.reply) {
            std::cout << *a.reply;
            return 0;
        }
        const fs::path out = a.command == "demo" ? a.get("--out", "out/demo") : a.get("--out");
        // A root the job reads (KITTI's; a world given with --root, unless it is the job's own
        // inside --out) stays apart from what the job writes.
        if (const auto root = a.find("--root"); root && (a.command == "kitti" || !tool::lies_within(*root, out)))
            tool::require_apart(out, "--out", tool::root_inputs(*root), a.help);
        if (const auto folds = a.find("--folds")) tool::require_apart(out, "--out", {*folds}, a.help);
        tool::require_output_folder(out, "--out", a.help);
        if (a.command == "demo") return demo(a);
        if (a.command == "sim") return sim_tables(a);
        return kitti_table(a);
    });
}
