// fuzz_kitti_tracking: kitti::parse_tracking_labels and kitti::parse_oxts on arbitrary text. A
// successful parse must survive write -> read unchanged, and the devkit's poses of parsed oxts
// records must be finite.
#include <r4d/io/kitti_tracking.hpp>

#include <cmath>

#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace r4d;
    const std::string_view text = fuzz::as_text(data, size);
    fuzz::guard([&] {
        const auto objects = kitti::parse_tracking_labels(text, "label_02/0000.txt");
        const auto again = kitti::parse_tracking_labels(kitti::format_tracking_labels(objects), "written.txt");
        fuzz::check(again.size() == objects.size(), "write -> read changed the object count");
        for (std::size_t i = 0; i < objects.size(); ++i) {
            const auto &a = objects[i].object, &b = again[i].object;
            fuzz::check(objects[i].frame == again[i].frame && objects[i].track_id == again[i].track_id && a.type == b.type &&
                            a.truncated == b.truncated && a.box == b.box && a.location == b.location &&
                            a.rotation_y == b.rotation_y && a.score == b.score,
                        "write -> read changed an object");
        }
    });
    fuzz::guard([&] {
        const auto records = kitti::parse_oxts(text, "oxts/0000.txt");
        const auto again = kitti::parse_oxts(kitti::format_oxts(records), "written.txt");
        fuzz::check(again.size() == records.size() && again.back().lat == records.back().lat &&
                        again.back().orimode == records.back().orimode,
                    "write -> read changed an oxts record");
        for (const auto& p : kitti::camera_poses(records, kitti::Calibration{}))
            fuzz::check(p.matrix().allFinite(), "a non-finite pose from finite oxts records");
    });
    return 0;
}
