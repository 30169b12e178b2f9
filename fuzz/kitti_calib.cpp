// fuzz_kitti_calib: kitti::parse_calib on arbitrary text. A successful parse must hold a valid P2
// and must survive write -> read unchanged.
#include <r4d/io/kitti.hpp>

#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace r4d;
    fuzz::guard([&] {
        const kitti::Calibration c = kitti::parse_calib(fuzz::as_text(data, size), "fuzz.txt");
        fuzz::check(c.p2.P().allFinite() && c.p2.fx() > 0 && c.p2.fy() > 0, "invalid P2 parsed");
        const kitti::Calibration d = kitti::parse_calib(kitti::format_calib(c), "written.txt");
        fuzz::check(d.p2.P() == c.p2.P() && d.p0 == c.p0 && d.p1 == c.p1 && d.p3 == c.p3 && d.r0_rect == c.r0_rect &&
                        d.tr_velo_to_cam == c.tr_velo_to_cam && d.tr_imu_to_velo == c.tr_imu_to_velo,
                    "write -> read changed the calibration");
    });
    return 0;
}
