// Atomic file output (a failing writer leaves the old file intact and no temporary behind) and
// determinism (the same seed trains bit-identical weights and predictions).
#include <doctest/doctest.h>

#include <r4d/estimator.hpp>
#include <r4d/io/file_lock.hpp>
#include <r4d/io/safetensors.hpp>
#include <r4d/train/trainer.hpp>

#include "r4d/core/eigen.hpp"

#include <bit>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <sys/resource.h>
#include <unistd.h>

#include <csignal>
#include <iterator>
#include <limits>

using namespace r4d;
namespace fs = std::filesystem;

namespace {

using Geo = Estimator<backbone::None, nodes<BoxEmbedding<8>>, edges<SharedReference, GeoDistance<8>>,
                      fusion::Attention<1, 8>, heads<AbsoluteHead, RelativeHead>>;

fs::path fresh_dir(const std::string& name) {
    const fs::path dir = fs::temp_directory_path() / ("r4d_test_reliability_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir;
}

std::string contents(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream os;
    os << in.rdbuf();
    return os.str();
}

// Frames whose box heights follow a hidden per-frame scale k / distance, with 0-3 references.
std::vector<Frame> frames(int n, std::uint64_t seed) {
    Rng rng(seed);
    std::vector<Frame> out;
    for (int i = 0; i < n; ++i) {
        Frame f;
        f.id = std::to_string(i);
        f.width = 320;
        f.height = 96;
        const double k = rng.uniform(50.0, 150.0);
        const auto box = [&](double d) {
            const double h = k / d, cx = rng.uniform(40.0, 280.0), cy = 40 + 200.0 / d;
            return Box2D(cx - 0.8 * h, cy - 0.5 * h, cx + 0.8 * h, cy + 0.5 * h);
        };
        for (int t = 0; t < 2; ++t) {
            const double d = rng.uniform(40.0, 120.0);
            f.targets.push_back({box(d), "Car", d});
        }
        for (int r = static_cast<int>(rng.below(4)); r > 0; --r) {
            const double d = rng.uniform(8.0, 40.0);
            f.references.push_back({box(d), d, ReferenceKind::lidar, 1.0, "Car"});
        }
        out.push_back(std::move(f));
    }
    return out;
}

// Every weight's bit pattern, so that == means bit-identical (0.0 and -0.0 differ).
std::vector<std::uint32_t> all_weights(Geo& est) {
    std::vector<std::uint32_t> bits;
    est.visit_parameters([&](const std::string&, nn::Parameter& p) {
        for (Eigen::Index i = 0; i < p.value.size(); ++i) bits.push_back(std::bit_cast<std::uint32_t>(p.value.data()[i]));
    });
    return bits;
}

}  // namespace

TEST_CASE("a writer that fails leaves the old file intact and no temporary file") {
    const fs::path dir = fresh_dir("atomic");
    const fs::path results = dir / "results.txt";
    io::write_text_atomically(results, "old results\n");
    for (const bool r4d_error : {true, false}) {
        CAPTURE(r4d_error);
        const auto failing = [&](std::ostream& out) {
            out << "new results, half writ";
            out.flush();
            if (r4d_error) throw Error("writer", "simulated failure");
            throw std::runtime_error("simulated crash of the writer");
        };
        if (r4d_error)
            CHECK_THROWS_WITH_AS(io::write_atomically(results, failing), "writer: simulated failure", r4d::Error);
        else
            CHECK_THROWS_WITH_AS(io::write_atomically(results, failing), "simulated crash of the writer", std::runtime_error);
        CHECK(contents(results) == "old results\n");
        CHECK(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}) == 1);  // no temporary left
    }
    io::write_text_atomically(results, "new results\n");
    CHECK(contents(results) == "new results\n");
    CHECK(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}) == 1);
    fs::remove_all(dir);
}

TEST_CASE("a checkpoint that cannot be written leaves the previous one loadable") {
    const fs::path dir = fresh_dir("checkpoint");
    const fs::path ckpt = dir / "best.safetensors";
    Geo a({.seed = 3});
    a.save(ckpt);
    const std::string saved = contents(ckpt);
    // A full disk: files may grow to 100 bytes only (RLIMIT_FSIZE; the signal it raises ignored,
    // so the write fails with EFBIG as on a full device).
    {
        rlimit old{};
        REQUIRE(::getrlimit(RLIMIT_FSIZE, &old) == 0);
        const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
        rlimit full = old;
        full.rlim_cur = 100;
        REQUIRE(::setrlimit(RLIMIT_FSIZE, &full) == 0);
        Geo b({.seed = 4});
        CHECK_THROWS_WITH_AS(b.save(ckpt), doctest::Contains("write failed"), r4d::Error);
        ::setrlimit(RLIMIT_FSIZE, &old);
        std::signal(SIGXFSZ, old_handler);
    }
    CHECK(contents(ckpt) == saved);
    CHECK(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}) == 1);  // no temporary left
    Geo c({.seed = 5});
    c.load(ckpt);
    CHECK(all_weights(c) == all_weights(a));

    // What a killed non-atomic writer would leave: a truncated file is an error on load, not a crash.
    const fs::path half = dir / "half.safetensors";
    std::ofstream(half, std::ios::binary) << saved.substr(0, saved.size() / 2);
    CHECK_THROWS_AS(c.load(half), r4d::Error);
    fs::remove_all(dir);
}

TEST_CASE("training twice with the same seed gives bit-identical weights and predictions") {
    // Assumes ONE thread: the test build does not enable OpenMP, so Eigen's GEMMs run serially.
    // With more threads results are deterministic per thread count, not across counts.
    REQUIRE(nn::threads() == 1);
    const auto train = frames(24, 11), val = frames(8, 12);
    train::TrainerOptions opt{.epochs = 3, .batch_frames = 4, .lr = 3e-3, .warmup_iters = 4};
    opt.augmentation = train::Augmentation{.sigma = 20.0};  // the augmentation draws from the seed too
    opt.progress = train::TrainerOptions::Progress::never;
    const auto run = [&](std::uint64_t seed) {
        auto o = opt;
        o.seed = seed;
        Geo est({.seed = 1});
        train::Trainer<Geo>(o).fit(est, train, val);
        std::vector<double> predictions;
        for (const Frame& f : val)
            for (const auto& p : est.predict(f)) predictions.push_back(p.distance);
        return std::pair{all_weights(est), predictions};
    };
    const auto first = run(7), second = run(7), other = run(8);
    CHECK(first.first == second.first);
    CHECK(first.second == second.second);
    CHECK(first.first != other.first);     // the seed matters: the check above could fail
    CHECK(Geo({.seed = 1}).predict(val[0])[0].distance != first.second[0]);  // training changed the model
}

TEST_CASE("a training run interrupted and resumed from its state gives the uninterrupted run bit for bit") {
    REQUIRE(nn::threads() == 1);
    const fs::path dir = fresh_dir("resume");
    const auto train = frames(24, 21), val = frames(8, 22);
    train::TrainerOptions opt{.epochs = 4, .batch_frames = 4, .lr = 3e-3, .warmup_iters = 4, .reference_dropout = 0.3};
    opt.augmentation = train::Augmentation{.sigma = 20.0};
    opt.progress = train::TrainerOptions::Progress::never;
    Geo whole({.seed = 1});
    const auto uninterrupted = train::Trainer<Geo>(opt).fit(whole, train, val);

    opt.resume = dir / "state.safetensors";
    opt.on_epoch = [](const train::EpochReport& e) { return e.epoch < 2; };  // "interrupted" after epoch 2
    Geo first({.seed = 1});
    CHECK(train::Trainer<Geo>(opt).fit(first, train, val).epochs.size() == 2);
    REQUIRE(fs::is_regular_file(opt.resume));
    CHECK(all_weights(first) != all_weights(whole));

    opt.on_epoch = nullptr;
    Geo resumed({.seed = 2});  // another initialisation: the state replaces it
    const auto report = train::Trainer<Geo>(opt).fit(resumed, train, val);
    CHECK(all_weights(resumed) == all_weights(whole));
    REQUIRE(report.epochs.size() == 4);
    CHECK(report.epochs[3].train_loss == uninterrupted.epochs[3].train_loss);
    CHECK(report.epochs[0].val->abs_rel == uninterrupted.epochs[0].val->abs_rel);  // restored from the state
    CHECK(report.best_epoch == uninterrupted.best_epoch);

    // A finished state gives the trained model at once; a state of other options is refused.
    Geo again({.seed = 3});
    train::Trainer<Geo>(opt).fit(again, train, val);
    CHECK(all_weights(again) == all_weights(whole));
    opt.lr = 1e-3;
    Geo other({.seed = 1});
    CHECK_THROWS_WITH_AS(train::Trainer<Geo>(opt).fit(other, train, val),
                         doctest::Contains("training state of another run"), r4d::Error);
    fs::remove_all(dir);
}

// ---- issue 30: out of memory, one run per state, what training keeps --------------------------

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define R4D_TEST_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define R4D_TEST_ASAN 1
#endif

#ifndef R4D_TEST_ASAN  // AddressSanitizer ends the process on an allocation of this size
TEST_CASE("a failed allocation leaves a matrix empty, not holding the freed buffer") {
    // 2^40 floats (4 TiB): more than this machine's memory, so malloc fails and Eigen throws.
    // Eigen's own resize would free the 3 x 3 buffer first and keep its pointer, which the
    // destructor would free again (abort: double free).
    Matrix m = Matrix::Ones(3, 3);
    CHECK_THROWS_AS(resize(m, Eigen::Index(1) << 20, Eigen::Index(1) << 20), std::bad_alloc);
    CHECK(m.size() == 0);
    resize(m, 2, 2);  // usable again
    m.setConstant(1);
    CHECK(m.sum() == 4);
}
#endif

namespace {
// A short quiet run that writes its state to `state`.
train::TrainerOptions resumable(int epochs, const fs::path& state) {
    train::TrainerOptions opt{.epochs = epochs, .batch_frames = 4, .lr = 3e-3, .warmup_iters = 2};
    opt.progress = train::TrainerOptions::Progress::never;
    opt.resume = state;
    return opt;
}
}  // namespace

TEST_CASE("a second training run on the same state is refused, naming the first run's process") {
    const fs::path dir = fresh_dir("lock");
    const auto train = frames(8, 31);
    const train::TrainerOptions opt = resumable(1, dir / "model.safetensors.state");
    {
        // The first run's lock, as a live run holds it while it trains.
        const io::FileLock live(opt.resume.string() + ".lock", "a live run", io::FileLock::File::remove);
        Geo est({.seed = 1});
        const std::string refusal = "another training run is using this training state, process " + std::to_string(::getpid());
        CHECK_THROWS_WITH_AS(train::Trainer<Geo>(opt).fit(est, train), doctest::Contains(refusal.c_str()), r4d::Error);
    }
    Geo est({.seed = 1});
    train::Trainer<Geo>(opt).fit(est, train);  // the lock released: the run goes ahead
    CHECK(fs::is_regular_file(opt.resume));
    CHECK(!fs::exists(opt.resume.string() + ".lock"));  // a finished run leaves no lock file
    fs::remove_all(dir);
}

TEST_CASE("a training state with a non-finite or negative optimiser moment is refused on resume") {
    const fs::path dir = fresh_dir("bad_state");
    const auto train = frames(8, 41);
    train::TrainerOptions opt = resumable(2, dir / "state.safetensors");
    opt.on_epoch = [](const train::EpochReport&) { return false; };  // interrupted after epoch 1
    Geo first({.seed = 1});
    train::Trainer<Geo>(opt).fit(first, train);
    opt.on_epoch = nullptr;
    const io::SafeTensors good = io::read_safetensors(opt.resume);
    std::string moment;
    for (const auto& [name, t] : good.tensors)
        if (name.ends_with(".exp_avg_sq")) moment = name;
    REQUIRE(!moment.empty());
    for (const float bad : {-1.0f, std::numeric_limits<float>::quiet_NaN()}) {
        io::SafeTensors st = good;
        st.tensors[moment].values[0] = bad;
        io::write_safetensors(opt.resume, st);
        Geo resumed({.seed = 1});
        const std::string refusal = opt.resume.string() + ": " + moment + ": value";
        CHECK_THROWS_WITH_AS(train::Trainer<Geo>(opt).fit(resumed, train), doctest::Contains(refusal.c_str()), r4d::Error);
    }
    fs::remove_all(dir);
}

TEST_CASE("keep_best ends training with the best validation epoch's weights, also when resumed") {
    const fs::path dir = fresh_dir("keep_best");
    const auto train = frames(24, 51), val = frames(8, 52);
    train::TrainerOptions opt{.epochs = 6, .batch_frames = 4, .lr = 2e-2, .warmup_iters = 2, .keep_best = true};
    opt.progress = train::TrainerOptions::Progress::never;
    opt.checkpoint = dir / "best.safetensors";  // the trainer's own copy of the best epoch, to compare with
    Geo whole({.seed = 1});
    const auto report = train::Trainer<Geo>(opt).fit(whole, train, val);
    REQUIRE(report.best_epoch >= 1);
    REQUIRE(report.best_epoch < opt.epochs);  // an earlier epoch than the last: keep_best must restore it
    Geo best({.seed = 9});
    best.load(opt.checkpoint);
    CHECK(all_weights(whole) == all_weights(best));
    CHECK(eval::evaluate(whole, val).metrics.abs_rel == doctest::Approx(report.best_abs_rel));

    // Interrupted after every epoch and resumed: the same weights (the best so far is in the state).
    opt.checkpoint.clear();
    opt.resume = dir / "state.safetensors";
    opt.on_epoch = [](const train::EpochReport&) { return false; };
    Geo resumed({.seed = 1});
    for (int e = 0; e < opt.epochs; ++e) train::Trainer<Geo>(opt).fit(resumed, train, val);
    opt.on_epoch = nullptr;
    train::Trainer<Geo>(opt).fit(resumed, train, val);
    CHECK(all_weights(resumed) == all_weights(whole));
    fs::remove_all(dir);
}
