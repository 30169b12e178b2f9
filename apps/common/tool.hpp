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
inline void require_output_folder(const fs::path& dir, const std::string& flag = "--out") {
    std::error_code ec;
    if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
        throw UsageError{flag + ": '" + dir.string() + "' exists and is not a folder"};
    fs::create_directories(dir, ec);
    if (ec) throw r4d::Error(dir.string(), "cannot create the output folder: " + ec.message());
    const fs::path probe = dir / ".r4d-write-check";
    {
        std::ofstream out(probe);
        if (!out.good()) throw r4d::Error(dir.string(), "the output folder is not writable");
    }
    fs::remove(probe, ec);
}

}  // namespace tool
