#pragma once
// The rules every r4d tool's main follows (r4d-kitti, r4d-sim, r4d-reproduce, custom_reference):
// every exception ends the tool with ONE line on stderr, "<tool>: <file or part>: <problem>", and
// a documented exit status: 0 done, 1 bad data or a failure (a file, the operating system, memory),
// 2 a usage error (the line ends with a pointer to the --help that explains it; args.hpp parses the
// arguments). Outputs are checked before any long work.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <new>
#include <string>
#include <system_error>
#include <vector>

#include <nlohmann/json.hpp>

#include <r4d/core/error.hpp>

namespace tool {

namespace fs = std::filesystem;

struct UsageError {
    std::string message;
    std::string help{};  // where the usage is: "r4d train --help" (empty: "<tool> --help")
};

// A message on one line: line breaks (a weight file's list of mismatches) become "; ".
inline std::string one_line(std::string text) {
    while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
    std::string out;
    for (std::size_t i = 0; i < text.size(); ++i) {
        if (text[i] != '\n') {
            out += text[i];
            continue;
        }
        out += "; ";
        while (i + 1 < text.size() && text[i + 1] == ' ') ++i;
    }
    return out;
}

// Runs body() (returning the exit status) under the rules above.
template <class Body>
int run(const char* name, Body&& body) noexcept {
    const auto fail = [&](const std::string& message, int status) {
        std::cerr << name << ": " << one_line(message) << "\n";
        return status;
    };
    try {
        return body();
    } catch (const UsageError& e) {
        return fail(e.message + " (" + (e.help.empty() ? std::string(name) + " --help" : e.help) + ")", 2);
    } catch (const r4d::Error& e) {
        return fail(e.what(), 1);
    } catch (const fs::filesystem_error& e) {  // from the operating system: a symlink loop, no permission
        std::string where = e.path1().string();
        if (!e.path2().empty()) where += " -> " + e.path2().string();
        return fail((where.empty() ? "" : where + ": ") + e.code().message(), 1);
    } catch (const nlohmann::json::exception& e) {
        return fail(std::string("malformed JSON: ") + e.what(), 1);
    } catch (const std::bad_alloc&) {
        return fail("out of memory", 1);
    } catch (const std::exception& e) {
        return fail(e.what(), 1);
    } catch (...) {
        return fail("unknown error", 1);
    }
}

// An output folder, made and proven writable before the work that fills it: an existing file
// there, or a folder that cannot be written, is an error now rather than after hours of training.
// `help` (e.g. "r4d predict --help") is where a usage error points; empty: "<tool> --help".
inline void require_output_folder(const fs::path& dir, const std::string& flag = "--out", const std::string& help = {}) {
    std::error_code ec;
    if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
        throw UsageError{flag + ": '" + dir.string() + "' exists and is not a folder", help};
    fs::create_directories(dir, ec);
    if (ec) throw r4d::Error(dir.string(), "cannot create the output folder: " + ec.message());
    const fs::path probe = dir / ".r4d-write-check";
    {
        std::ofstream out(probe);
        if (!out.good()) throw r4d::Error(dir.string(), "the output folder is not writable");
    }
    fs::remove(probe, ec);
}

// An output file (a model), proven before the work that writes it: a file name (not empty, not
// ending in '/', not an existing folder), in a folder that is made and writable, with `siblings`
// (FILE.state, ...) free of folders of those names too.
inline void require_output_file(const fs::path& file, const std::string& flag,
                                const std::vector<std::string>& siblings = {}, const std::string& help = {}) {
    const std::string text = file.string();
    if (text.empty()) throw UsageError{flag + " needs a file name, got ''", help};
    if (!file.has_filename() || file.filename() == "." || file.filename() == "..")
        throw UsageError{flag + ": '" + text + "' names a folder, not a file", help};
    std::error_code ec;
    for (const std::string& suffix : siblings)
        if (fs::is_directory(text + suffix, ec))
            throw UsageError{flag + ": '" + text + suffix + "' is a folder", help};
    if (fs::is_directory(file, ec)) throw UsageError{flag + ": '" + text + "' is a folder, not a file", help};
    require_output_folder(file.has_parent_path() ? file.parent_path() : fs::path("."), flag + "'s folder", help);
}

// The folders and files a KITTI-format root is read from (real KITTI or an r4d world).
inline std::vector<fs::path> root_inputs(const fs::path& root) {
    std::vector<fs::path> in;
    for (const char* part : {"label_2", "calib", "image_2", "ImageSets", "lidar", "radar", "map", "depth", "world.json"})
        in.push_back(root / part);
    return in;
}

namespace detail {
inline fs::path resolved(const fs::path& p) {  // absolute, with the symbolic links of its existing part resolved
    std::error_code ec;
    fs::path r = fs::weakly_canonical(fs::absolute(p, ec), ec);
    return ec ? fs::absolute(p).lexically_normal() : r;
}
inline bool within(const fs::path& inner, const fs::path& outer) {  // of resolved paths
    auto i = inner.begin();
    for (auto o = outer.begin(); o != outer.end(); ++o, ++i) {
        if (o->empty()) continue;  // a trailing separator
        if (i == inner.end() || *i != *o) return false;
    }
    return true;
}
}  // namespace detail

// Whether `inner` is `outer` or lies inside it (symbolic links resolved).
inline bool lies_within(const fs::path& inner, const fs::path& outer) {
    return detail::within(detail::resolved(inner), detail::resolved(outer));
}

// Outputs never land on inputs: `out` may not be, lie inside or contain any of `inputs` (symbolic
// links resolved), so that no output replaces a label, a calibration or a model a command reads.
inline void require_apart(const fs::path& out, const std::string& flag, const std::vector<fs::path>& inputs,
                          const std::string& help = {}) {
    using detail::within;
    const fs::path o = detail::resolved(out);
    for (const fs::path& input : inputs) {
        const fs::path i = detail::resolved(input);
        if (within(o, i) || within(i, o))
            throw UsageError{flag + ": '" + out.string() + "' " + (o == i ? "is" : within(o, i) ? "lies inside" : "contains") +
                             " '" + input.string() + "', which this command reads",
                             help};
    }
}

}  // namespace tool
