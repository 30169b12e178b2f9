#pragma once
// Atomic file output: write to a temporary file beside the target, flush, then rename over it,
// so that a killed run never leaves a half-written file that later loads. The temporary name is
// unique to the process and call (<file>.tmp.<pid>.<n>), so concurrent writers cannot mix.
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <system_error>

#include "r4d/core/error.hpp"

namespace r4d::io {

// Calls write(stream) on a temporary file, then renames it to `path`. On any failure the
// temporary file is removed and r4d::Error names the path.
inline void write_atomically(const std::filesystem::path& path, const std::function<void(std::ostream&)>& write) {
    namespace fs = std::filesystem;
    if (path.has_parent_path()) {
        std::error_code ec;
        fs::create_directories(path.parent_path(), ec);
        require(!ec, path.string(), "cannot create folder: ", ec.message());
    }
    // A name of this process and call: two writers of one path never share a temporary file.
    static std::atomic<unsigned long> calls{0};
    const fs::path tmp = path.string() + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(calls++);
    try {
        {
            std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
            require(out.good(), tmp.string(), "cannot open for writing");
            write(out);
            out.flush();
            require(out.good(), tmp.string(), "write failed");
        }
        std::error_code ec;
        fs::rename(tmp, path, ec);
        require(!ec, path.string(), "cannot rename temporary file into place: ", ec.message());
    } catch (...) {
        std::error_code ignored;
        fs::remove(tmp, ignored);
        throw;
    }
}

inline void write_text_atomically(const std::filesystem::path& path, const std::string& text) {
    write_atomically(path, [&](std::ostream& out) { out << text; });
}

}  // namespace r4d::io
