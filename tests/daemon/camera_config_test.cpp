// The [camera] keys of the frame sources: controls by v4l2-ctl's names, the
// settle period, the projector's refresh rate, the libcamera source and the
// pixel formats each kind reads.
#include <gtest/gtest.h>

#include "daemon/config.hpp"

namespace keystone::daemon {
namespace {

std::string errorOf(const std::string& text) {
    try {
        parseConfig(text, "test.conf");
    } catch (const ConfigError& e) {
        return e.what();
    }
    return "";
}

TEST(CameraConfig, ControlsSettleAndProjectorRate) {
    const Config c = parseConfig(
        "[camera]\nsource = \"v4l2\"\npixel_format = \"nv12\"\nsettle_s = 1.5\nprojector_refresh_hz = 60\n"
        "[camera.controls]\nwhite_balance_automatic = false\nauto_exposure = 1\nexposure_time_absolute = 160\n"
        "power_line_frequency = 1\n",
        "cam.conf");
    EXPECT_EQ(c.pixelFormat, "nv12");
    EXPECT_DOUBLE_EQ(c.controls.settleSeconds, 1.5);
    EXPECT_DOUBLE_EQ(c.controls.projectorRefreshHz, 60);
    // Name order: manual exposure mode before the exposure it allows.
    const std::vector<std::pair<std::string, int64_t>> want = {
        {"auto_exposure", 1}, {"exposure_time_absolute", 160}, {"power_line_frequency", 1}, {"white_balance_automatic", 0}};
    EXPECT_EQ(c.controls.byName, want);
}

TEST(CameraConfig, LibcameraSource) {
    const Config c = parseConfig("[camera]\nsource = \"libcamera\"\nid = \"platform/vimc.0 Sensor B\"\n", "lc.conf");
    EXPECT_EQ(c.camera, CameraKind::Libcamera);
    EXPECT_EQ(c.cameraId, "platform/vimc.0 Sensor B");
    EXPECT_EQ(parseConfig("[camera]\nsource = \"libcamera\"\npixel_format = \"yuv420\"\n", "x").pixelFormat, "yuv420");
}

TEST(CameraConfig, BadValuesNameFileLineKeyAndReason) {
    EXPECT_EQ(errorOf("[camera]\nsettle_s = -1\n"), "test.conf:2: camera.settle_s: must be between 0 and 60");
    EXPECT_EQ(errorOf("[camera]\nprojector_refresh_hz = 1e9\n"),
              "test.conf:2: camera.projector_refresh_hz: must be between 0 and 480");
    EXPECT_EQ(errorOf("[camera.controls]\n\"Exposure Time\" = 3\n"),
              "test.conf:2: camera.controls.Exposure Time: not a control name as v4l2-ctl prints it (lower case, "
              "digits, _)");
    EXPECT_EQ(errorOf("[camera.controls]\ngain = 1.5\n"),
              "test.conf:2: camera.controls.gain: must be an integer or true/false");
    EXPECT_EQ(errorOf("[camera]\ncontrols = 3\n"),
              "test.conf:2: camera.controls: must be a table of v4l2-ctl control names and integers");
    EXPECT_EQ(errorOf("[camera]\nsource = \"v4l2\"\npixel_format = \"yuv420\"\n"),
              "test.conf:3: camera.pixel_format: \"yuv420\" is not read from a v4l2 camera");
    EXPECT_EQ(errorOf("[camera]\nsource = \"libcamera\"\npixel_format = \"mjpeg\"\n"),
              "test.conf:3: camera.pixel_format: \"mjpeg\" is not read from a libcamera camera");
}

}  // namespace
}  // namespace keystone::daemon
