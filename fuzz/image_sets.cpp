// fuzz_image_sets: kitti::parse_image_set on arbitrary text. A successful parse lists valid,
// distinct ids and reads back the same from one id per line.
#include <r4d/io/kitti.hpp>

#include <set>

#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace r4d;
    fuzz::guard([&] {
        const auto ids = kitti::parse_image_set(fuzz::as_text(data, size), "fuzz.txt");
        fuzz::check(!ids.empty(), "empty image set parsed");
        std::string text;
        for (const auto& id : ids) {
            fuzz::check(kitti::valid_id(id), "invalid id parsed");
            text += id + '\n';
        }
        fuzz::check(std::set<std::string>(ids.begin(), ids.end()).size() == ids.size(), "duplicate ids parsed");
        fuzz::check(kitti::parse_image_set(text, "written.txt") == ids, "write -> read changed the ids");
    });
    return 0;
}
