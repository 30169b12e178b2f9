// fuzz_tool_args: the tools' argument vectors. The first byte picks the tool (r4d-kitti, r4d-sim,
// r4d-reproduce, r4d), the rest splits at '\0' into argv[1..]. A parser may accept the vector or throw
// tool::UsageError or r4d::Error (the tool then exits 2 or 1 with one line); nothing else may
// escape, and no vector may crash or hang it. Parsing writes nothing.
#include <string>
#include <vector>

#include "../apps/common/tool.hpp"
#include "harness.hpp"

void parse_r4d_kitti_args(int argc, char** argv);
void parse_r4d_sim_args(int argc, char** argv);
void parse_r4d_reproduce_args(int argc, char** argv);
void parse_r4d_args(int argc, char** argv);

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    if (size == 0 || size > 4096) return 0;
    std::vector<std::string> args{"tool"};
    std::string current;
    for (std::size_t i = 1; i < size; ++i) {
        if (data[i] == '\0') {
            args.push_back(current);
            current.clear();
        } else {
            current += static_cast<char>(data[i]);
        }
    }
    args.push_back(current);
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int argc = static_cast<int>(args.size());
    r4d::fuzz::guard([&] {
        try {
            switch (data[0] % 4) {
                case 0: parse_r4d_kitti_args(argc, argv.data()); break;
                case 1: parse_r4d_sim_args(argc, argv.data()); break;
                case 2: parse_r4d_reproduce_args(argc, argv.data()); break;
                default: parse_r4d_args(argc, argv.data()); break;
            }
        } catch (const tool::UsageError&) {  // the expected answer to a bad vector
        }
    });
    return 0;
}
