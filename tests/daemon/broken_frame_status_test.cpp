// The broken-frame check (vision/planar/broken_frame.hpp) in `status`: with
// the simulated wall ending inside the projected frame (sim effect
// wall_edge, a recess 0.7 m behind), the frame is on two surfaces, the
// daemon does not track, and `status` says why with "broken_frame": true;
// on the whole wall it tracks and the key is absent.
#include <gtest/gtest.h>

#include <fstream>

#include "daemon_test_util.hpp"

namespace keystone::daemon {
namespace {

using nlohmann::json;
using testing::Client;
using testing::DaemonProcess;
using testing::deadline;
using testing::monotonicSeconds;
using testing::TempDir;

std::string writeConfig(const std::string& dir, const std::string& effects) {
    const std::string path = dir + "/keystoned.conf";
    std::ofstream(path) << "[camera]\nsource = \"sim\"\nwidth = 640\nheight = 480\nframe_rate = 30\n"
                           "[sim]\nscenario = \"hold\"\npace = \"lockstep\"\nseed = 7\neffects = \"" + effects + "\"\n"
                           "[display]\nkind = \"headless\"\nrenderer = \"cpu\"\n"
                           "[content]\npattern = \"checkerboard\"\nwidth = 640\nheight = 360\n";
    return path;
}

// Status replies until `done` holds or `seconds` pass; the last one.
template <typename Done>
json statusUntil(Client& c, double seconds, Done done) {
    json s;
    const double end = deadline(seconds);
    do s = c.request({{"cmd", "status"}});
    while (!done(s) && monotonicSeconds() < end);
    return s;
}

TEST(DaemonBrokenFrameStatus, AFrameOverTheWallsEdgeIsReported) {
    TempDir dir;
    DaemonProcess d(dir.path(), writeConfig(dir.path(), "wall_edge=0.8"));
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client c(d.socket());
    const json s = statusUntil(c, 60, [](const json& r) {
        return r.value("broken_frame", false) && r.value("frames_processed", 0) >= 12;
    });
    EXPECT_EQ(s.value("broken_frame", false), true) << s.dump() << d.log();
    EXPECT_EQ(s.value("calibrated", false), true) << s.dump();
    EXPECT_NE(s.value("state", ""), "tracking") << s.dump();
    EXPECT_EQ(d.terminate(10 * testing::patience()), 0) << d.log();
}

TEST(DaemonBrokenFrameStatus, AFrameOnTheWallIsNot) {
    TempDir dir;
    DaemonProcess d(dir.path(), writeConfig(dir.path(), ""));
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client c(d.socket());
    // Tracking, then 8 more frames: the whole window of the flag.
    json s = statusUntil(c, 60, [](const json& r) { return r.value("state", "") == "tracking"; });
    ASSERT_EQ(s.value("state", ""), "tracking") << s.dump() << d.log();
    const int from = s.value("frames_processed", 0);
    s = statusUntil(c, 60, [&](const json& r) {
        return r.contains("broken_frame") || r.value("frames_processed", 0) >= from + 10;
    });
    EXPECT_FALSE(s.contains("broken_frame")) << s.dump();
    EXPECT_GE(s.value("frames_processed", 0), from + 10) << s.dump();
    EXPECT_EQ(s.value("state", ""), "tracking") << s.dump();
    EXPECT_EQ(d.terminate(10 * testing::patience()), 0) << d.log();
}

}  // namespace
}  // namespace keystone::daemon
