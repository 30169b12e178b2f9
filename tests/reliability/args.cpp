// The commands' one argument parser (apps/common/args.hpp) over their declarations
// (apps/<command>/args.hpp): what it accepts, what it refuses and the one line it says.
#include <doctest/doctest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "common/args.hpp"
#include "common/tool.hpp"
#include "r4d-kitti/args.hpp"
#include "r4d-reproduce/args.hpp"
#include "r4d-sim/args.hpp"
#include "r4d/args.hpp"

namespace {

tool::args::Parsed parse(const tool::args::Spec& spec, std::vector<std::string> args) {
    std::vector<const char*> argv{spec.tool.c_str()};
    for (const auto& a : args) argv.push_back(a.c_str());
    return tool::args::parse(spec, static_cast<int>(argv.size()), argv.data());
}

// The usage error's line and its pointer, as tool::run prints them.
std::string refusal(const tool::args::Spec& spec, std::vector<std::string> args) {
    try {
        parse(spec, std::move(args));
    } catch (const tool::UsageError& e) {
        return e.message + " (" + e.help + ")";
    }
    return "accepted";
}

}  // namespace

TEST_CASE("the parser reads every declared type and refuses what does not fit") {
    const auto& r4d = r4d_cli::arguments();
    const std::vector<std::string> train{"train", "--root", "r", "--split", "s", "--model", "geometry", "--out", "m"};
    auto with = [&](std::vector<std::string> extra) {
        auto v = train;
        v.insert(v.end(), extra.begin(), extra.end());
        return v;
    };
    const auto a = parse(r4d, with({"--epochs", "3", "--sigma", "50", "--seed", "7", "--radar"}));
    CHECK(a.command == "train");
    CHECK(a.integer<int>("--epochs", 1) == 3);
    CHECK(a.number("--sigma", 0) == 50);
    CHECK(a.integer<std::uint64_t>("--seed", 1) == 7);
    CHECK(a.on("--radar"));
    CHECK_FALSE(a.on("--map"));
    CHECK(a.number("--cutoff", 40) == 40);  // absent: the default

    CHECK(refusal(r4d, with({"--epochs", "2.9"})) == "--epochs needs an integer, got '2.9' (r4d train --help)");
    CHECK(refusal(r4d, with({"--epochs", "0"})) == "--epochs must lie in [1, 100000], got 0 (r4d train --help)");
    CHECK(refusal(r4d, with({"--sigma", "nan"})) == "--sigma needs a number, got 'nan' (r4d train --help)");
    CHECK(refusal(r4d, with({"--split", "t"})) == "--split given twice (r4d train --help)");
    CHECK(refusal(r4d, with({"--radar", "--radar"})) == "--radar given twice (r4d train --help)");
    CHECK(refusal(r4d, with({"--draw", "x"})) == "unknown argument '--draw' for train (r4d train --help)");
    CHECK(refusal(r4d, with({"--epochs"})) == "--epochs needs a value (r4d train --help)");
    CHECK(refusal(r4d, {"train", "--root", "r"}) == "train needs --split (r4d train --help)");
    CHECK(refusal(r4d, {}) == "missing command (r4d --help)");
    CHECK(refusal(r4d, {"trian"}) == "unknown command 'trian' (r4d --help)");
    CHECK(refusal(r4d, {"evaluate", "--model", "m", "--root", "r", "--split", "s", "--precision", "fp16"}) ==
          "--precision is fp32 or bf16, got 'fp16' (r4d evaluate --help)");
}

TEST_CASE("--help and --version answer without parsing the rest") {
    const auto& r4d = r4d_cli::arguments();
    CHECK(parse(r4d, {"--help"}).reply == r4d.usage);
    CHECK(parse(r4d, {"--version"}).reply.value().rfind("r4d ", 0) == 0);
    const auto help = parse(r4d, {"train", "--epochs", "2.9", "--help"});  // refused only after --help
    REQUIRE(help.reply);
    CHECK(help.reply->rfind("usage: r4d train --root DIR --split S", 0) == 0);
    CHECK(help.reply->find("(in [1, 100000])") != std::string::npos);
    CHECK(parse(r4d_sim::arguments(), {"evaluate-ground", "-h"}).reply.value().rfind("usage: r4d-sim evaluate-ground DIR", 0) == 0);
}

TEST_CASE("each command's declarations") {
    const auto& sim = r4d_sim::arguments();
    const auto g = parse(sim, {"--out", "w", "--frames", "12", "--seed", "18446744073709551615", "--lighting", "day",
                               "--size", "64x32"});
    CHECK(g.command.empty());
    CHECK(g.integer<std::uint64_t>("--seed", 0) == 18446744073709551615ULL);
    CHECK(g.size("--size") == std::pair{64, 32});
    CHECK(refusal(sim, {"--out", "w", "--frames", "12", "--seed", "1"}) == "r4d-sim needs --lighting (r4d-sim --help)");
    CHECK(refusal(sim, {"--out", "w", "--frames", "0", "--seed", "1", "--lighting", "day"}).rfind("--frames must lie in [1, ", 0) == 0);
    CHECK(refusal(sim, {"--out", "w", "--frames", "2", "--seed", "1", "--lighting", "day", "--size", "64"}) ==
          "--size needs WxH, got '64' (r4d-sim --help)");
    CHECK(parse(sim, {"evaluate-ground", "w"}).positionals == std::vector<std::string>{"w"});
    CHECK(refusal(sim, {"evaluate-ground"}) == "evaluate-ground needs DIR (r4d-sim evaluate-ground --help)");
    CHECK(refusal(sim, {"evaluate-ground", "a", "b"}) == "unknown argument 'b' for evaluate-ground (r4d-sim evaluate-ground --help)");

    const auto& kitti = r4d_kitti::arguments();
    CHECK(parse(kitti, {"stats", "--root", "k", "--split", "s", "--classes", "Car,Van"}).list("--classes") ==
          std::vector<std::string>{"Car", "Van"});
    CHECK(refusal(kitti, {"stats", "--root", "k", "--split", "s", "--classes", "Car,,Van"}) ==
          "--classes has an empty item in 'Car,,Van' (r4d-kitti stats --help)");
    CHECK(refusal(kitti, {"stats", "--root", "k", "--split", "s", "--cutoff", "0"}) ==
          "--cutoff must be > 0, got 0 (r4d-kitti stats --help)");
    CHECK(refusal(kitti, {"stats", "--root", "k", "--split", "s", "--folds", "3"}) ==
          "unknown argument '--folds' for stats (r4d-kitti stats --help)");

    const auto& reproduce = reproduce::arguments();
    CHECK(parse(reproduce, {"demo", "--quick", "--reference-dropout", "0.25"}).number("--reference-dropout", 0) == 0.25);
    CHECK(refusal(reproduce, {"demo", "--reference-dropout", "1"}) ==
          "--reference-dropout must lie in [0, 1), got 1 (r4d-reproduce demo --help)");
    CHECK(refusal(reproduce, {"sim", "--table", "main,mian", "--out", "o"}).rfind("--table has an unknown item 'mian'", 0) == 0);
    CHECK(refusal(reproduce, {"sim", "--table", "main", "--out", "o", "--box-noise", "0.6"}) ==
          "--box-noise must lie in [0, 0.5], got 0.6 (r4d-reproduce sim --help)");
    CHECK(parse(reproduce, {"sim", "--table", "main", "--out", "o", "--seed", "3"}).integer<std::uint64_t>("--seed", 1) == 3);
    CHECK(refusal(reproduce, {"sim", "--table", "main", "--out", "o", "--seed", "0"}) ==
          "--seed must lie in [1, 1000000000], got 0 (r4d-reproduce sim --help)");
    CHECK(refusal(reproduce, {"kitti", "--out", "o"}) == "kitti needs --root (r4d-reproduce kitti --help)");
}

TEST_CASE("outputs apart from inputs: whole path components, symbolic links resolved, both directions") {
    namespace fs = std::filesystem;
    const fs::path root = fs::temp_directory_path() / "r4d_test_apart";
    fs::remove_all(root);
    fs::create_directories(root / "kitti" / "label_2");
    fs::create_directory_symlink(root / "kitti" / "label_2", root / "link");
    const auto why = [&](const fs::path& out) {
        try {
            tool::require_apart(out, "--out", tool::root_inputs(root / "kitti"));
        } catch (const tool::UsageError& e) {
            return e.message;
        }
        return std::string("apart");
    };
    CHECK(why(root / "kitti" / "label_2").find("' is '") != std::string::npos);
    CHECK(why(root / "kitti" / "label_2" / "x").find("lies inside") != std::string::npos);
    CHECK(why(root / "kitti" / "label_2" / ".." / "calib").find("' is '") != std::string::npos);
    CHECK(why(root / "kitti").find("contains") != std::string::npos);
    CHECK(why(root / "link" / "deeper").find("lies inside") != std::string::npos);
    CHECK(why(root / "kitti" / "label_2_predictions") == "apart");  // a name that only begins the same
    CHECK(why(root / "kitti" / "predictions") == "apart");
    CHECK(why(root / "elsewhere") == "apart");
    CHECK(tool::lies_within(root / "kitti" / "label_2", root / "kitti"));
    CHECK(!tool::lies_within(root / "kitti2", root / "kitti"));
    fs::remove_all(root);
}

TEST_CASE("an output file is a file name in a writable folder, checked before any work") {
    namespace fs = std::filesystem;
    const fs::path root = fs::temp_directory_path() / "r4d_test_output_file";
    fs::remove_all(root);
    fs::create_directories(root / "folder");
    const auto why = [&](const fs::path& out) {
        try {
            tool::require_output_file(out, "--out", {".state"});
        } catch (const tool::UsageError& e) {
            return e.message;
        }
        return std::string("ok");
    };
    CHECK(why("") == "--out needs a file name, got ''");
    CHECK(why(root / "folder").find("is a folder, not a file") != std::string::npos);
    CHECK(why(root.string() + "/new/").find("names a folder, not a file") != std::string::npos);
    CHECK(why(root / "new" / "..").find("names a folder") != std::string::npos);
    fs::create_directories(root / "m.safetensors.state");
    CHECK(why(root / "m.safetensors").find("m.safetensors.state' is a folder") != std::string::npos);
    CHECK(why(root / "sub" / "model.safetensors") == "ok");
    CHECK(fs::is_directory(root / "sub"));  // made, and proven writable
    fs::remove_all(root);
}
