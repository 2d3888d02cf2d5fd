// `calibrate camera` through the daemon's socket on the simulated board
// session (sim scenario "board"): the board's calibration.yml has a camera
// 4% off the truth; a person (the simulator) shows a printed checkerboard
// at pose after pose; the daemon guides on subscribe, solves, writes the
// camera's keys of calibration.yml and keeps the projector's. The written
// focal lengths against the rig's truth; a calibration whose client went
// away goes on and is aborted from another client, the file kept; the
// recorded views solve offline (keystone-tool calibrate-camera) to the
// same camera.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "daemon_test_util.hpp"
#include "drivers/calibration_store.hpp"
#include "sim/card_session.hpp"
#include "sim/rig.hpp"

namespace keystone::daemon {
namespace {

using nlohmann::json;
using testing::Client;
using testing::DaemonProcess;
using testing::deadline;
using testing::monotonicSeconds;
using testing::patience;
using testing::readAll;
using testing::TempDir;

std::string writeConfig(const std::string& dir) {
    const std::string path = dir + "/keystoned.conf";
    std::ofstream(path) << "[camera]\nsource = \"sim\"\nwidth = 320\nheight = 240\nframe_rate = 30\n"
                           "[sim]\nscenario = \"board\"\npace = \"lockstep\"\n"
                           "[display]\nkind = \"sim-projector\"\nrenderer = \"cpu\"\n"
                           "[content]\npattern = \"checkerboard\"\nwidth = 640\nheight = 360\n";
    return path;
}

int runCtl(const std::string& socket, const std::string& args, std::string* out) {
    return testing::runKeystonectl(socket, args, out);
}

json statusUntil(Client& c, const std::function<bool(const json&)>& done, double seconds) {
    const double end = deadline(seconds);
    json s;
    do s = c.request({{"cmd", "status"}});
    while (!done(s) && monotonicSeconds() < end);
    return s;
}

TEST(DaemonLiveCalibration, CalibratesTheCameraFromAPrintedBoardAndKeepsTheProjectorKeys) {
    TempDir dir;
    const std::string state = dir.path() + "/state";
    std::filesystem::create_directories(state);
    const vision::ProCamPair truth = sim::defaultPair(320, 240);
    const sim::BoardSession board = sim::defaultBoardSession();
    // A calibrated board whose camera intrinsics are 4% off.
    vision::ProCamPair off = truth;
    off.camera.K(0, 0) *= 1.04;
    off.camera.K(1, 1) *= 1.04;
    const std::string file = state + "/calibration.yml";
    drivers::saveCalibrationFile(file, off);
    const std::string before = readAll(file);
    const vision::ProCamPair original = drivers::loadCalibrationFile(file);

    DaemonProcess d(dir.path(), writeConfig(dir.path()));
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client c(d.socket());
    json s = c.request({{"cmd", "status"}});
    ASSERT_EQ(s["calibrated"], true) << s.dump();

    // Refused: no board size or square, bad ones, and keystonectl's usage
    // errors.
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "camera"}, {"square", 0.025}})["error"]["code"],
              "bad_request");
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "camera"}, {"inner", {9, 6}}})["error"]["code"],
              "bad_request");
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "camera"}, {"inner", {9, 6}}, {"square", -1}})["error"]["code"],
              "bad_request");
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "camera"}, {"inner", {9, 6}}, {"square", 0.025}, {"fd", true}})
                  ["error"]["code"],
              "bad_request");
    std::string out;
    EXPECT_EQ(runCtl(d.socket(), "calibrate camera --inner 9x6", &out), 2) << out;
    EXPECT_EQ(runCtl(d.socket(), "calibrate camera --square 0.025", &out), 2) << out;
    EXPECT_EQ(runCtl(d.socket(), "calibrate camera --inner 9x6 --square 0.025 --card 0.4x0.3", &out), 2) << out;

    const json request = {{"cmd", "calibrate"}, {"what", "camera"}, {"inner", {board.inner.width, board.inner.height}},
                          {"square", board.squareMetres}};
    {
        // Started by a client that then goes away: the calibration goes on
        // (frames keep coming) until another client aborts it; the file is
        // as it was.
        Client gone(d.socket());
        ASSERT_TRUE(gone.sendRaw(request.dump() + "\n"));
        s = statusUntil(c, [](const json& j) { return j.value("calibrating", "") == "camera"; }, 10);
        ASSERT_EQ(s.value("calibrating", ""), "camera") << s.dump();
    }
    const uint64_t frames = s["calibration_progress"].value("frames", uint64_t{0});
    s = statusUntil(
        c, [&](const json& j) { return j.contains("calibration_progress") && j["calibration_progress"].value("frames", uint64_t{0}) > frames + 5; },
        10 * patience());
    ASSERT_EQ(s.value("calibrating", ""), "camera") << s.dump();
    EXPECT_FALSE(s["calibration_progress"]["missing"].empty()) << s.dump();
    out.clear();
    EXPECT_EQ(runCtl(d.socket(), "calibrate abort", &out), 0) << out;
    EXPECT_FALSE(c.request({{"cmd", "status"}}).contains("calibrating"));
    EXPECT_EQ(readAll(file), before);

    // The whole session, guided on subscribe, recorded.
    Client events(d.socket());
    ASSERT_EQ(events.request({{"cmd", "subscribe"}})["ok"], true);
    const std::string recording = dir.path() + "/views";
    std::filesystem::create_directories(recording);
    json withDir = request;
    withDir["dir"] = recording;
    const json r = c.request(withDir, 120 * patience());
    ASSERT_EQ(r["ok"], true) << r.dump() << d.log();
    std::vector<std::string> stages;
    std::vector<std::string> missing;
    std::string line;
    const double end = deadline(5);
    while (monotonicSeconds() < end && (stages.empty() || stages.back() != "stored") && events.readLine(&line, 1)) {
        const json e = json::parse(line, nullptr, false);
        if (e.value("event", "") != "calibration" || e.value("what", "") != "camera") continue;
        stages.push_back(e.value("stage", ""));
        for (const auto& m : e.value("missing", json::array())) missing.push_back(m.get<std::string>());
    }
    ASSERT_FALSE(stages.empty());
    EXPECT_EQ(stages.front(), "started");
    EXPECT_NE(std::find(stages.begin(), stages.end(), "pose_taken"), stages.end());
    EXPECT_NE(std::find(stages.begin(), stages.end(), "solving"), stages.end());
    EXPECT_EQ(stages.back(), "stored");
    // It said what was missing, in the person's terms.
    const auto said = [&](const std::string& what) {
        return std::any_of(missing.begin(), missing.end(),
                           [&](const std::string& m) { return m.find(what) != std::string::npos; });
    };
    EXPECT_TRUE(said("tilt left")) << ::testing::PrintToString(missing);
    EXPECT_TRUE(said("corners of the view not covered")) << ::testing::PrintToString(missing);

    // The written camera against the truth; the projector's keys kept.
    EXPECT_EQ(r.value("file", ""), file);
    const vision::ProCamPair stored = drivers::loadCalibrationFile(file);
    const double fx = stored.camera.K(0, 0), fy = stored.camera.K(1, 1);
    const double fxTrue = truth.camera.K(0, 0), fyTrue = truth.camera.K(1, 1);
    std::printf("daemon camera calibration: %d views, RMS %.3f px; fx %.3f (truth %.3f, %.3f%%), fy %.3f (truth "
                "%.3f, %.3f%%), cx %.2f (%.2f), cy %.2f (%.2f)\n",
                r.value("poses", 0), r.value("rms_px", 0.0), fx, fxTrue, 100 * (fx / fxTrue - 1), fy, fyTrue,
                100 * (fy / fyTrue - 1), stored.camera.K(0, 2), truth.camera.K(0, 2), stored.camera.K(1, 2),
                truth.camera.K(1, 2));
    EXPECT_LE(std::abs(fx / fxTrue - 1), 0.003);
    EXPECT_LE(std::abs(fy / fyTrue - 1), 0.003);
    EXPECT_LT(r.value("rms_px", 9.0), 0.3) << r.dump();
    EXPECT_GE(r.value("poses", 0), 10) << r.dump();
    EXPECT_EQ(r["camera_matrix"][0].get<double>(), fx);
    EXPECT_TRUE(stored.projector.K.isApprox(original.projector.K, 1e-12));
    EXPECT_TRUE(stored.R.isApprox(original.R, 1e-12));
    EXPECT_TRUE(stored.t.isApprox(original.t, 1e-12));

    // The recorded views solved again offline: the same camera.
    EXPECT_EQ(r.value("recorded", ""), recording);
    ASSERT_EQ(::system(("'" KEYSTONE_BINARY_DIR "/bin/keystone-tool' calibrate-camera '" + recording +
                        "'/board-*.png --inner 9x6 --square 0.025 --out '" + dir.path() + "/offline.yml' --json > '" +
                        dir.path() + "/offline.json' 2>/dev/null")
                           .c_str()),
              0);
    const json offline = json::parse(readAll(dir.path() + "/offline.json"));
    EXPECT_NEAR(offline["camera_matrix"][0].get<double>(), fx, 1e-6 * fx) << offline.dump();
    EXPECT_NEAR(offline["camera_matrix"][4].get<double>(), fy, 1e-6 * fy) << offline.dump();

    s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["calibrated"], true);
    EXPECT_FALSE(s.contains("calibrating")) << s.dump();
    EXPECT_EQ(d.terminate(10 * patience()), 0) << d.log();
}

}  // namespace
}  // namespace keystone::daemon
