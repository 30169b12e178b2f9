#pragma once
// Shared by every fuzz_<name> harness: r4d::Error is the expected answer to bad input; anything
// else that escapes (another exception type) or any broken invariant the harness checks is a bug,
// reported by abort() so that libFuzzer saves the input. Crashes and sanitizer reports abort on
// their own.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string_view>

#include <r4d/core/error.hpp>

namespace r4d::fuzz {

inline std::string_view as_text(const std::uint8_t* data, std::size_t size) {
    return {reinterpret_cast<const char*>(data), size};
}

[[noreturn]] inline void bug(const char* what) {
    std::fprintf(stderr, "r4d fuzz: %s\n", what);
    std::abort();
}

// Fails the run unless `condition` holds (an invariant of a successful parse or prediction).
inline void check(bool condition, const char* what) {
    if (!condition) bug(what);
}

// Runs body(); r4d::Error is fine, any other exception is a bug.
template <class Body>
void guard(Body&& body) {
    try {
        body();
    } catch (const r4d::Error&) {
    } catch (const std::exception& e) {
        std::fprintf(stderr, "r4d fuzz: unexpected exception (not r4d::Error): %s\n", e.what());
        std::abort();
    } catch (...) {
        bug("unexpected exception of unknown type");
    }
}

}  // namespace r4d::fuzz
