#pragma once
// The one argument parser of every r4d command. A command declares its flags (apps/<command>/args.hpp:
// a Spec, one Command per subcommand, each flag with its type and range); parse() checks an argument
// vector against them and either returns the parsed flags or throws tool::UsageError with one line
// and a pointer to the subcommand's --help. What parse() accepts, the accessors read without
// failing: a number is a number in its range, an integer an integer, a choice one of its values.
//
//   --help, -h   the command's usage (first argument) or the subcommand's (anywhere after it, before
//                anything else is checked)
//   --version    the project's version
//
// A flag given twice is refused; values follow their flag as the next argument ("--out DIR").
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include <r4d/version.hpp>

#include "tool.hpp"

namespace tool::args {

enum class Type {
    text,     // any string
    path,     // a file or folder (any non-empty string)
    integer,  // a whole number in [lo, hi]
    number,   // a finite number in [lo, hi] (or with an open end)
    on,       // a switch: no value
    choice,   // one of `choices`
    list,     // a comma-separated list of non-empty items (of `choices`, when given)
    size,     // WxH: two integers in [lo, hi]
};

constexpr double unbounded = std::numeric_limits<double>::infinity();

struct Flag {
    std::string name;   // "--epochs"
    Type type = Type::text;
    std::string value;  // the value's placeholder in the usage ("N", "DIR")
    std::string help;   // what it does, for the subcommand's --help
    double lo = -unbounded, hi = unbounded;
    bool lo_open = false, hi_open = false;  // (lo, ...] or [..., hi)
    std::vector<std::string> choices;
    bool required = false;
};

// The declarations: one line each.
inline Flag flag(std::string name, Type type, std::string value, std::string help, double lo = -unbounded,
                 double hi = unbounded) {
    Flag f;
    f.name = std::move(name), f.type = type, f.value = std::move(value), f.help = std::move(help);
    f.lo = lo, f.hi = hi;
    return f;
}
inline Flag text(std::string name, std::string value, std::string help = {}) {
    return flag(std::move(name), Type::text, std::move(value), std::move(help));
}
inline Flag path(std::string name, std::string value, std::string help = {}) {
    return flag(std::move(name), Type::path, std::move(value), std::move(help));
}
inline Flag integer(std::string name, std::string value, double lo, double hi, std::string help = {}) {
    return flag(std::move(name), Type::integer, std::move(value), std::move(help), lo, hi);
}
inline Flag number(std::string name, std::string value, double lo, double hi, std::string help = {}) {
    return flag(std::move(name), Type::number, std::move(value), std::move(help), lo, hi);
}
inline Flag on(std::string name, std::string help = {}) { return flag(std::move(name), Type::on, {}, std::move(help)); }
inline Flag choice(std::string name, std::vector<std::string> choices, std::string help = {}) {
    Flag f = flag(std::move(name), Type::choice, {}, std::move(help));
    for (const auto& c : choices) f.value += (f.value.empty() ? "" : "|") + c;
    f.choices = std::move(choices);
    return f;
}
inline Flag list(std::string name, std::string value, std::vector<std::string> choices = {}, std::string help = {}) {
    Flag f = flag(std::move(name), Type::list, std::move(value), std::move(help));
    f.choices = std::move(choices);
    return f;
}
inline Flag size(std::string name, std::string value, double lo, double hi, std::string help = {}) {
    return flag(std::move(name), Type::size, std::move(value), std::move(help), lo, hi);
}
inline Flag required(Flag f) {
    f.required = true;
    return f;
}
inline Flag open_below(Flag f) {  // (lo, ...
    f.lo_open = true;
    return f;
}
inline Flag open_above(Flag f) {  // ..., hi)
    f.hi_open = true;
    return f;
}

struct Command {
    std::string name;                      // "train"; "" for the command run without a subcommand
    std::vector<Flag> flags;
    std::vector<std::string> positionals;  // required positional arguments ("DIR"), in order
    std::string about;                     // what it does, for its --help
};

struct Spec {
    std::string tool;   // "r4d"
    std::string usage;  // the whole command's usage (`tool --help`)
    std::vector<Command> commands;
};

namespace detail {

inline std::string format(double v) {
    char s[48];
    if (v == std::floor(v) && std::abs(v) < 1e20) std::snprintf(s, sizeof s, "%.0f", v);  // 18446744073709551615
    else std::snprintf(s, sizeof s, "%.15g", v);
    return s;
}

inline std::string join_or(const std::vector<std::string>& items) {
    std::string s;
    for (std::size_t i = 0; i < items.size(); ++i)
        s += (i == 0 ? "" : i + 1 == items.size() ? " or " : ", ") + items[i];
    return s;
}

// "in [1, 100000]", "in [0, 1)", "> 0", ">= 2", or "" when unbounded.
inline std::string range(const Flag& f) {
    const bool has_lo = std::isfinite(f.lo), has_hi = std::isfinite(f.hi);
    if (has_lo && has_hi)
        return "in " + std::string(f.lo_open ? "(" : "[") + format(f.lo) + ", " + format(f.hi) + (f.hi_open ? ")" : "]");
    if (has_lo) return (f.lo_open ? "> " : ">= ") + format(f.lo);
    if (has_hi) return (f.hi_open ? "< " : "<= ") + format(f.hi);
    return "";
}

inline bool in_range(const Flag& f, long double v) {
    if (f.lo_open ? !(v > f.lo) : !(v >= f.lo)) return false;
    if (f.hi_open ? !(v < f.hi) : !(v <= f.hi)) return false;
    return true;
}

template <class T>
bool whole(std::string_view text, T& out) {
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), out);
    return ec == std::errc{} && end == text.data() + text.size() && !text.empty();
}

// An integer's value, as wide as it may be: negative ones as long long, others unsigned.
inline std::optional<long double> integer_value(std::string_view text) {
    if (!text.empty() && text.front() == '-') {
        long long v = 0;
        if (whole(text, v)) return static_cast<long double>(v);
    } else {
        unsigned long long v = 0;
        if (whole(text, v)) return static_cast<long double>(v);
    }
    return std::nullopt;
}

inline std::optional<double> number_value(std::string_view text) {
    double v = 0;
    if (whole(text, v) && std::isfinite(v)) return v;
    return std::nullopt;
}

inline std::vector<std::string> split(std::string_view text) {
    std::vector<std::string> items;
    for (std::size_t b = 0;;) {
        const std::size_t e = text.find(',', b);
        items.emplace_back(text.substr(b, e == std::string_view::npos ? std::string_view::npos : e - b));
        if (e == std::string_view::npos) return items;
        b = e + 1;
    }
}

}  // namespace detail

// The subcommand's usage, from its declarations.
inline std::string command_usage(const Spec& spec, const Command& c) {
    std::string out = "usage: " + spec.tool + (c.name.empty() ? "" : " " + c.name);
    const std::size_t indent = out.size();
    std::size_t line = 0;  // where the current line starts
    const auto add = [&](const std::string& word) {
        if (out.size() - line + 1 + word.size() > 100) {
            out += "\n" + std::string(indent, ' ');
            line = out.size() - indent;
        }
        out += " " + word;
    };
    for (const auto& p : c.positionals) add(p);
    for (const Flag& f : c.flags) {
        std::string s = f.name + (f.type == Type::on ? "" : " " + (f.value.empty() ? std::string("VALUE") : f.value));
        add(f.required ? s : "[" + s + "]");
    }
    out += "\n";
    if (!c.about.empty()) out += "\n" + c.about + "\n";
    bool any = false;
    for (const Flag& f : c.flags) {
        std::string about = f.help;
        const std::string r = (f.type == Type::integer || f.type == Type::number || f.type == Type::size) ? detail::range(f) : "";
        if (!r.empty()) about += std::string(about.empty() ? "" : " ") + "(" + r + ")";
        if (about.empty()) continue;
        if (!any) out += "\n", any = true;
        std::string head = "  " + f.name;
        if (head.size() < 22) head.resize(22, ' ');
        else head += "\n" + std::string(22, ' ');
        out += head + about + "\n";
    }
    return out;
}

// What parse() found.
struct Parsed {
    std::string command;                // the subcommand ("" for the command without one)
    std::optional<std::string> reply;   // --help or --version: print this on stdout and exit 0
    std::vector<std::string> positionals;
    std::map<std::string, std::string, std::less<>> values;
    std::set<std::string, std::less<>> switches;
    std::string help;                   // "r4d train --help", for the errors the command finds later

    // A usage error of this subcommand (one line, then the pointer to its --help).
    UsageError error(std::string message) const { return UsageError{std::move(message), help}; }

    bool has(std::string_view flag) const { return values.count(flag) > 0 || switches.count(flag) > 0; }
    bool on(std::string_view flag) const { return switches.count(flag) > 0; }
    std::optional<std::string> find(std::string_view flag) const {
        const auto it = values.find(flag);
        return it == values.end() ? std::nullopt : std::optional<std::string>(it->second);
    }
    // A flag's value; a required flag's (checked by parse), or an error naming the flag.
    std::string get(std::string_view flag) const {
        if (const auto v = find(flag)) return *v;
        throw error((command.empty() ? "" : command + " ") + "needs " + std::string(flag));
    }
    std::string get(std::string_view flag, std::string fallback) const { return find(flag).value_or(std::move(fallback)); }
    double number(std::string_view flag, double fallback) const {
        const auto v = find(flag);
        return v ? detail::number_value(*v).value_or(fallback) : fallback;
    }
    // An integer flag's value as T (its declared range fits T); "-0" reads 0.
    template <class T = long long>
    T integer(std::string_view flag, T fallback) const {
        const auto v = find(flag);
        if (!v) return fallback;
        long long negative = 0;
        unsigned long long positive = 0;
        if (!v->empty() && v->front() == '-') return detail::whole(*v, negative) ? static_cast<T>(negative) : fallback;
        return detail::whole(*v, positive) ? static_cast<T>(positive) : fallback;
    }
    std::vector<std::string> list(std::string_view flag) const {
        const auto v = find(flag);
        return v ? detail::split(*v) : std::vector<std::string>{};
    }
    // WxH as {W, H}.
    template <class T = int>
    std::optional<std::pair<T, T>> size(std::string_view flag) const {
        const auto v = find(flag);
        if (!v) return std::nullopt;
        const std::size_t x = v->find('x');
        std::pair<T, T> out{};
        if (!detail::whole(std::string_view(*v).substr(0, x), out.first) ||
            !detail::whole(std::string_view(*v).substr(x + 1), out.second))
            return std::nullopt;
        return out;
    }
};

// Checks one value against its declaration.
inline void check(const Flag& f, const std::string& v, const std::string& help) {
    const auto fail = [&](const std::string& m) { throw UsageError{f.name + " " + m, help}; };
    const auto ranged = [&](long double x) {
        if (!detail::in_range(f, x)) {
            const std::string r = detail::range(f);
            fail((r.rfind("in ", 0) == 0 ? "must lie " : "must be ") + r + ", got " + v);
        }
    };
    switch (f.type) {
        case Type::text: break;
        case Type::path:
            if (v.empty()) fail("needs a path, got ''");
            break;
        case Type::integer: {
            const auto x = detail::integer_value(v);
            if (!x) fail("needs an integer, got '" + v + "'");
            ranged(*x);
            break;
        }
        case Type::number: {
            const auto x = detail::number_value(v);
            if (!x) fail("needs a number, got '" + v + "'");
            ranged(*x);
            break;
        }
        case Type::size: {
            const std::size_t x = v.find('x');
            if (x == std::string::npos) fail("needs WxH, got '" + v + "'");
            for (const std::string_view part : {std::string_view(v).substr(0, x), std::string_view(v).substr(x + 1)}) {
                const auto n = detail::integer_value(part);
                if (!n) fail("needs WxH (two integers), got '" + v + "'");
                if (!detail::in_range(f, *n)) fail("needs WxH, each " + detail::range(f) + ", got " + v);
            }
            break;
        }
        case Type::choice:
            if (std::find(f.choices.begin(), f.choices.end(), v) == f.choices.end())
                fail("is " + detail::join_or(f.choices) + ", got '" + v + "'");
            break;
        case Type::list:
            for (const std::string& item : detail::split(v)) {
                if (item.empty()) fail("has an empty item in '" + v + "'");
                if (!f.choices.empty() && std::find(f.choices.begin(), f.choices.end(), item) == f.choices.end())
                    fail("has an unknown item '" + item + "' (" + detail::join_or(f.choices) + ")");
            }
            break;
        case Type::on: break;
    }
}

// Parses argv against the spec. The first argument names the subcommand, unless the spec has a
// command without a name, which then takes the vector when the first argument names no other.
inline Parsed parse(const Spec& spec, int argc, const char* const* argv) {
    const std::string top = spec.tool + " --help";
    Parsed a;
    a.help = top;
    const std::string first = argc >= 2 ? argv[1] : "";
    if (first == "--help" || first == "-h") {
        a.reply = spec.usage;
        return a;
    }
    if (first == "--version") {
        a.reply = spec.tool + " " + R4D_VERSION_STRING + "\n";
        return a;
    }
    const Command* cmd = nullptr;
    const Command* unnamed = nullptr;
    for (const Command& c : spec.commands) {
        if (c.name.empty()) unnamed = &c;
        else if (argc >= 2 && c.name == first) cmd = &c;
    }
    int i = 2;
    if (!cmd && unnamed) cmd = unnamed, i = 1;
    if (!cmd) throw UsageError{argc < 2 ? "missing command" : "unknown command '" + first + "'", top};
    a.command = cmd->name;
    a.help = spec.tool + (cmd->name.empty() ? "" : " " + cmd->name) + " --help";
    const std::string of = cmd->name.empty() ? "" : " for " + cmd->name;
    // --help or --version anywhere answers before anything else is checked.
    for (int k = i; k < argc; ++k) {
        const std::string_view f = argv[k];
        if (f == "--help" || f == "-h") a.reply = command_usage(spec, *cmd);
        else if (f == "--version") a.reply = spec.tool + " " + R4D_VERSION_STRING + "\n";
        if (a.reply) return a;
    }
    for (; i < argc; ++i) {
        const std::string f = argv[i];
        const Flag* flag = nullptr;
        for (const Flag& d : cmd->flags)
            if (d.name == f) flag = &d;
        if (!flag) {
            if ((f.size() > 1 && f[0] == '-') || a.positionals.size() >= cmd->positionals.size())
                throw UsageError{"unknown argument '" + f + "'" + of, a.help};
            a.positionals.push_back(f);
            continue;
        }
        if (a.has(f)) throw UsageError{f + " given twice", a.help};
        if (flag->type == Type::on) {
            a.switches.insert(f);
            continue;
        }
        if (i + 1 >= argc) throw UsageError{f + " needs a value", a.help};
        const std::string v = argv[++i];
        check(*flag, v, a.help);
        a.values.emplace(f, v);
    }
    for (const Flag& d : cmd->flags)
        if (d.required && !a.has(d.name))
            throw UsageError{(cmd->name.empty() ? spec.tool : cmd->name) + " needs " + d.name, a.help};
    if (a.positionals.size() < cmd->positionals.size())
        throw UsageError{(cmd->name.empty() ? spec.tool : cmd->name) + " needs " + cmd->positionals[a.positionals.size()],
                         a.help};
    return a;
}

}  // namespace tool::args
