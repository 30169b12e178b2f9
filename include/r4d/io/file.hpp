#pragma once
// Whole files as bytes: the one place r4d reads a file it then parses (weights, labels, images).
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <string_view>

#include "r4d/core/error.hpp"

namespace r4d::io {

// The file's bytes; a missing or unreadable file is an error naming it and what it should be.
inline std::string read_file(const std::filesystem::path& path, std::string_view what = "file") {
    std::ifstream in(path, std::ios::binary);
    require(in.good(), path.string(), "cannot open ", what, " for reading");
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    require(!in.bad(), path.string(), "read failed (", what, ")");
    return bytes;
}

}  // namespace r4d::io
