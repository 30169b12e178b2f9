// fuzz_tool_args: the commands' argument vectors, parsed by apps/common/args.hpp against each
// command's declarations (apps/<command>/args.hpp). The first byte picks the command (r4d-kitti,
// r4d-sim, r4d-reproduce, r4d), the rest splits at '\0' into argv[1..]. The parser either accepts
// the vector, and then every declared value reads back as declared (a number in its range, an
// integer an integer, every required flag present), or throws tool::UsageError with one non-empty
// line and a pointer to a --help; nothing else may escape, and no vector may crash or hang it.
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "../apps/r4d-kitti/args.hpp"
#include "../apps/r4d-reproduce/args.hpp"
#include "../apps/r4d-sim/args.hpp"
#include "../apps/r4d/args.hpp"
#include "harness.hpp"

namespace {

using namespace tool::args;
using r4d::fuzz::check;

// What parse() accepted, the accessors read without falling back.
void check_values(const Spec& spec, const Parsed& a) {
    const Command* cmd = nullptr;
    for (const Command& c : spec.commands)
        if (c.name == a.command) cmd = &c;
    check(cmd != nullptr, "parsed a command that is not declared");
    check(a.positionals.size() == cmd->positionals.size(), "positional arguments of the wrong count");
    for (const Flag& f : cmd->flags) {
        if (!a.has(f.name)) {
            check(!f.required, "a required flag is missing");
            continue;
        }
        const double nan = std::numeric_limits<double>::quiet_NaN();
        switch (f.type) {
            case Type::number: {
                const double v = a.number(f.name, nan);
                check(std::isfinite(v) && detail::in_range(f, v), "a number outside its range");
                break;
            }
            case Type::integer: {
                const auto v = detail::integer_value(a.get(f.name));
                check(v && detail::in_range(f, *v), "an integer outside its range");
                break;
            }
            case Type::size: check(a.size<long long>(f.name).has_value(), "a WxH that does not read back"); break;
            case Type::list:
                for (const std::string& item : a.list(f.name)) check(!item.empty(), "an empty list item");
                break;
            case Type::on: check(a.on(f.name), "a switch that reads off"); break;
            case Type::choice:
            case Type::text:
            case Type::path: (void)a.get(f.name); break;
        }
    }
}

}  // namespace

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
    const Spec* specs[] = {&r4d_kitti::arguments(), &r4d_sim::arguments(), &reproduce::arguments(),
                           &r4d_cli::arguments()};
    const Spec& spec = *specs[data[0] % 4];
    r4d::fuzz::guard([&] {
        try {
            const Parsed a = parse(spec, argc, argv.data());
            if (a.reply) {
                check(!a.reply->empty(), "an empty --help or --version");
                return;
            }
            check_values(spec, a);
        } catch (const tool::UsageError& e) {  // the expected answer to a bad vector
            check(!e.message.empty() && !e.help.empty(), "a usage error without its line or its --help");
            check(tool::one_line(e.message).find('\n') == std::string::npos, "a usage error of several lines");
        }
    });
    return 0;
}
