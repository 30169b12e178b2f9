// r4d-reproduce demo: DisNet, Zhu & Fang and R4D on a small synthetic world.
#include "reproduce.hpp"

namespace reproduce {

int demo(const Args& a) {
    const fs::path out = a.get("--out", "out/demo");
    Scale s = scale(a, out).in("demo");
    if (s.name == "full") throw a.error("the demo has no full scale: r4d-reproduce sim --scale full");
    if (!s.quick()) s.epochs = 30, s.frames = 1000;
    const fs::path world = out / "world";
    ensure_world(world, world_settings(s, sim::Lighting::mixed), 4, s.frames);
    const Split d = load_world(world);
    std::fprintf(stderr, "demo: %zu train frames (%zu targets), %zu val frames (%zu targets)\n", d.train.size(),
                 experiments::count_targets(d.train), d.val.size(), experiments::count_targets(d.val));
    Report rep{out};
    // Zhu trains on a second thread beside R4D: each model is single-threaded and deterministic
    // on its own, so the numbers are those of one after the other, in about half the time.
    auto zhu = std::async(std::launch::async, [&] { return run<Zhu>("Zhu", d, s, {}); });
    train::TrainReport report;
    auto r4d = train_model<R4D>("R4D", d.train, s, {.sigma = s.sigma}, 1, report);
    std::vector<Row> rows{run_baseline("DisNet", baselines::DisNet{}, d), zhu.get()};
    rows.push_back(evaluate_row("R4D", *r4d, d, {}, report.seconds));
    best_and_worst_picture(*r4d, d.val, out / "attention.png");
    rep.add("demo", "Demo: DisNet, Zhu & Fang and R4D on a small synthetic world", rows);
    check_sanity(rep);
    std::cout << "wrote " << (out / "results.md").string() << ", " << (out / "attention.png").string() << "\n";
    return 0;
}

}  // namespace reproduce
