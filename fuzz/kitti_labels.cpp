// fuzz_kitti_labels: kitti::parse_labels on arbitrary text. A successful parse must hold valid
// boxes and must survive write -> read unchanged (KITTI writing is documented as lossless).
#include <r4d/io/kitti.hpp>

#include "harness.hpp"

namespace {

bool same(const r4d::Object3D& a, const r4d::Object3D& b) {
    return a.type == b.type && a.truncated == b.truncated && a.occluded == b.occluded && a.alpha == b.alpha &&
           a.box == b.box && a.height == b.height && a.width == b.width && a.length == b.length &&
           a.location == b.location && a.rotation_y == b.rotation_y && a.score == b.score;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace r4d;
    fuzz::guard([&] {
        const auto objects = kitti::parse_labels(fuzz::as_text(data, size), "fuzz.txt");
        for (const Object3D& o : objects) fuzz::check(o.box.x1() <= o.box.x2() && o.box.y1() <= o.box.y2(), "inverted box parsed");
        const auto again = kitti::parse_labels(kitti::format_labels(objects), "written.txt");
        fuzz::check(again.size() == objects.size(), "write -> read changed the object count");
        for (std::size_t i = 0; i < objects.size(); ++i) fuzz::check(same(objects[i], again[i]), "write -> read changed an object");
    });
    return 0;
}
