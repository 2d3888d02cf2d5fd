// The calibration check and `calibrate refine` through the daemon's socket:
// the simulated camera was knocked by 0.3 degrees on its mount after the
// board was calibrated (sim knob knock_yaw), the daemon tracks with the
// board's calibration.yml, says `calibration: suspect` in status with the
// camera's estimated turn, refuses to refine before it has enough wall
// poses, and `calibrate refine` writes R and t (every other key of the file
// as it was), resumes tracking with them, and takes a second round by
// itself once it has new poses.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "daemon_test_util.hpp"
#include "drivers/calibration_store.hpp"
#include "sim/rig.hpp"
#include "vision/planar/calibration_drift.hpp"

namespace keystone::daemon {
namespace {

using nlohmann::json;
using testing::Client;
using testing::DaemonProcess;
using testing::deadline;
using testing::monotonicSeconds;
using testing::readAll;
using testing::TempDir;

double degreesBetween(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
    return Eigen::AngleAxisd(a.transpose() * b).angle() * 180 / std::numbers::pi;
}

TEST(DaemonCalibrationRefine, FlagsTheKnockedCameraAndRefinesItsCalibration) {
    TempDir dir;
    const std::string state = dir.path() + "/state";
    std::filesystem::create_directories(state);
    const vision::ProCamPair board = sim::defaultPair(640, 480);
    const vision::ProCamPair truth =
        vision::turnCamera(board, Eigen::Vector3d(0, 0.3 * std::numbers::pi / 180, 0), Eigen::Vector3d::Zero());
    // The board's file, with a key of its own that a refinement must keep.
    const std::string file = state + "/calibration.yml";
    drivers::saveCalibrationFile(file, board);
    std::ofstream(file, std::ios::app) << "board_serial: \"KS-0042\"\n";
    const std::string config = dir.path() + "/keystoned.conf";
    std::ofstream(config) << "[camera]\nsource = \"sim\"\nwidth = 640\nheight = 480\nframe_rate = 30\n"
                             "[sim]\nscenario = \"handheld\"\npace = \"lockstep\"\neffects = \"knock_yaw=0.3\"\n"
                             "[display]\nkind = \"sim-projector\"\nrenderer = \"cpu\"\n"
                             "[content]\npattern = \"checkerboard\"\nwidth = 640\nheight = 360\n";

    DaemonProcess d(dir.path(), config);
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client c(d.socket());
    Client events(d.socket());
    ASSERT_EQ(events.request({{"cmd", "subscribe"}})["ok"], true);

    // Too early: a handful of poses at most.
    json r = c.request({{"cmd", "calibrate"}, {"what", "refine"}});
    EXPECT_EQ(r["ok"], false) << r.dump();
    EXPECT_EQ(r["error"]["code"], "failed");
    EXPECT_NE(r["error"].value("message", "").find("wall poses"), std::string::npos) << r.dump();
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "refine"}, {"card", {0.4, 0.3}}})["error"]["code"],
              "bad_request");
    EXPECT_EQ(readAll(file).find("KS-0042") != std::string::npos, true);

    json s;
    const double flagged = deadline(60);
    do s = c.request({{"cmd", "status"}});
    while (s.value("calibration", "") != "suspect" && monotonicSeconds() < flagged);
    ASSERT_EQ(s.value("calibration", ""), "suspect") << s.dump() << d.log();
    const json check = s["calibration_check"];
    EXPECT_LE(check.value("frames", 999), 300) << check.dump();
    EXPECT_NEAR(check["turn_deg"][1].get<double>(), 0.3, 0.06) << check.dump();
    std::printf("[ figures  ] daemon check: suspect after %d frames, turn %.3f deg\n", check.value("frames", 0),
                check["turn_deg"][1].get<double>());

    r = c.request({{"cmd", "calibrate"}, {"what", "refine"}}, 30 * testing::patience());
    ASSERT_EQ(r["ok"], true) << r.dump() << d.log();
    EXPECT_EQ(r.value("file", ""), file);
    EXPECT_LT(r.value("residual_after_px", 9.0), 0.8 * r.value("residual_before_px", 0.0)) << r.dump();
    vision::ProCamPair stored = drivers::loadCalibrationFile(file);
    const double once = degreesBetween(stored.R, truth.R);
    EXPECT_LT(once, 0.06);
    EXPECT_TRUE(stored.camera.K.isApprox(board.camera.K, 1e-12));
    EXPECT_NE(readAll(file).find("board_serial: \"KS-0042\""), std::string::npos) << readAll(file);
    s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s.value("calibration", ""), "ok") << s.dump();

    // The second round, by itself, once new poses are kept.
    std::string line;
    bool second = false;
    const double end = deadline(120);
    while (!second && monotonicSeconds() < end) {
        // No event for a while is no failure: on a loaded machine the
        // daemon may take seconds for the frames the round needs.
        if (!events.readLine(&line, 2)) {
            if (!d.running()) break;
            continue;
        }
        const json e = json::parse(line, nullptr, false);
        second = e.value("what", "") == "refine" && e.value("round", 0) == 2;
    }
    ASSERT_TRUE(second) << d.log();
    stored = drivers::loadCalibrationFile(file);
    const double twice = degreesBetween(stored.R, truth.R);
    std::printf("[ figures  ] daemon refine: R off the truth %.4f deg stale, %.4f once, %.4f twice\n",
                degreesBetween(board.R, truth.R), once, twice);
    EXPECT_LT(twice, 0.02);
    EXPECT_NE(readAll(file).find("KS-0042"), std::string::npos);
    s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s.value("calibration", ""), "ok") << s.dump();
    EXPECT_EQ(d.terminate(10 * testing::patience()), 0) << d.log();
}

}  // namespace
}  // namespace keystone::daemon
