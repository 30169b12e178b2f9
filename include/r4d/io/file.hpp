#pragma once
// Whole files as bytes: the one place r4d reads a file it then parses (weights, labels, images).
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <string_view>
#include <system_error>

#include "r4d/core/error.hpp"

namespace r4d::io {

// Files r4d reads are at most this large (labels, calibration, images, weights of any model r4d
// composes); a larger one is refused before it is read.
inline constexpr std::uintmax_t max_file_bytes = std::uintmax_t{4} << 30;  // 4 GiB

// Only a regular file is read: a folder, FIFO (which would block), device or socket where a file
// should be is an error naming the path and what it should be, as is a missing or unreadable one.
inline void require_regular_file(const std::filesystem::path& path, std::string_view what = "file") {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::file_status status = fs::status(path, ec);
    require(fs::exists(status), path.string(), what, " not found",
            ec && ec != std::errc::no_such_file_or_directory ? " (" + ec.message() + ")" : std::string());
    require(!fs::is_directory(status), path.string(), "is a folder, not a ", what);
    require(fs::is_regular_file(status), path.string(), "is not a regular file (a FIFO, device or socket), not a ",
            what);
}

// The file's bytes; a missing or unreadable file is an error naming it and what it should be.
inline std::string read_file(const std::filesystem::path& path, std::string_view what = "file") {
    require_regular_file(path, what);
    std::error_code ec;
    const std::uintmax_t size = std::filesystem::file_size(path, ec);
    require(!ec && size <= max_file_bytes, path.string(), what, ec ? " has no size: " + ec.message()
                                                                   : " of " + std::to_string(size) + " bytes is over the limit of " +
                                                                         std::to_string(max_file_bytes));
    std::ifstream in(path, std::ios::binary);
    require(in.good(), path.string(), "cannot open ", what, " for reading");
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    require(!in.bad(), path.string(), "read failed (", what, ")");
    return bytes;
}

}  // namespace r4d::io
