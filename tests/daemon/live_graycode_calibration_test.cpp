// `calibrate projector` with the Gray code (the default method) through the
// daemon's socket on the simulated session (sim scenario "graycode"): a
// person (the simulator) holds a printed 7x5 board of 55 mm squares at pose
// after pose, with the hand's tremor and motion blur while it is carried;
// the daemon plays the sequence at each still, new pose, decodes it on its
// worker, guides on subscribe, solves, stores calibration.yml (the file's
// other keys kept) and tracks with it. The stored pair against the rig's
// truth by issue 14's gates; the recorded session solved offline by
// keystone-tool calibrate-procam to the same pair; an abort keeps the old
// file; bad requests are refused.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include "daemon_test_util.hpp"
#include "drivers/calibration_store.hpp"
#include "sim/procam_board_session.hpp"
#include "sim/rig.hpp"
#include "vision/calibration.hpp"

namespace keystone::daemon {
namespace {

using nlohmann::json;
using testing::Client;
using testing::DaemonProcess;
using testing::TempDir;
using testing::deadline;
using testing::monotonicSeconds;
using testing::patience;
using testing::readAll;

std::string writeConfig(const std::string& dir) {
    const std::string path = dir + "/keystoned.conf";
    std::ofstream(path) << "[camera]\nsource = \"sim\"\nwidth = 320\nheight = 240\nframe_rate = 30\n"
                           "[sim]\nscenario = \"graycode\"\npace = \"lockstep\"\n"
                           "[display]\nkind = \"sim-projector\"\nrenderer = \"cpu\"\n"
                           "[content]\npattern = \"checkerboard\"\nwidth = 640\nheight = 360\n"
                           "[calibration]\nsettle_frames = 0\n";
    return path;
}

// The camera's keys of the rig, and a key of the board's own that a
// calibration must keep.
void writeCameraKeys(const std::string& file, const vision::CameraModel& camera) {
    cv::FileStorage fs(file, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
    cv::Mat K;
    cv::eigen2cv(camera.K, K);
    const auto& k = camera.distortion;
    fs << "camera_width" << camera.width << "camera_height" << camera.height << "camera_matrix" << K
       << "camera_distortion" << (cv::Mat_<double>(1, 5) << k.k1, k.k2, k.p1, k.p2, k.k3) << "board_serial"
       << "ks-0042";
}

// The next calibration event on a subscribed connection (null on timeout).
json nextCalibrationEvent(Client& events, double seconds) {
    const double end = deadline(seconds);
    std::string line;
    while (events.readLine(&line, std::max(0.1, end - monotonicSeconds()))) {
        const json e = json::parse(line, nullptr, false);
        if (e.value("event", "") == "calibration") return e;
    }
    return json();
}

TEST(DaemonLiveCalibration, GrayCodeOverAPrintedBoardMeetsTheGatesAndSolvesAgainOffline) {
    TempDir dir;
    const std::string state = dir.path() + "/state";
    std::filesystem::create_directories(state);
    const vision::ProCamPair truth = sim::defaultPair(320, 240);
    const std::string file = state + "/calibration.yml";
    writeCameraKeys(file, truth.camera);

    DaemonProcess d(dir.path(), writeConfig(dir.path()));
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client c(d.socket());
    const auto code = [&](const json& request) { return c.request(request)["error"].value("code", "ok"); };
    // Refused: a card with the Gray code, the board's keys with the
    // crosses, an unknown method, no square; keystonectl's usage errors.
    EXPECT_EQ(code({{"cmd", "calibrate"}, {"what", "projector"}, {"method", "graycode"}, {"card", {0.4, 0.3}}}),
              "bad_request");
    EXPECT_EQ(code({{"cmd", "calibrate"}, {"what", "projector"}, {"method", "crosses"}, {"inner", {7, 5}},
                    {"square", 0.055}}),
              "bad_request");
    EXPECT_EQ(code({{"cmd", "calibrate"}, {"what", "projector"}, {"method", "dots"}, {"inner", {7, 5}},
                    {"square", 0.055}}),
              "bad_request");
    EXPECT_EQ(code({{"cmd", "calibrate"}, {"what", "projector"}, {"inner", {7, 5}}}), "bad_request");
    std::string out;
    EXPECT_EQ(testing::runKeystonectl(d.socket(), "calibrate projector --inner 7x5", &out), 2) << out;
    EXPECT_EQ(testing::runKeystonectl(d.socket(), "calibrate projector --method graycode --card 0.4x0.3", &out), 2)
        << out;
    EXPECT_EQ(testing::runKeystonectl(d.socket(), "calibrate projector --method crosses --inner 7x5 --square 0.055",
                                      &out),
              2)
        << out;
    EXPECT_EQ(testing::runKeystonectl(d.socket(), "calibrate projector --method dots --inner 7x5 --square 0.055",
                                      &out),
              2)
        << out;

    // The session, started with no method (the Gray code is the default)
    // by a client that goes away; guided on subscribe; its result the
    // "stored" event.
    Client events(d.socket());
    ASSERT_EQ(events.request({{"cmd", "subscribe"}})["ok"], true);
    const std::string recording = dir.path() + "/session";
    {
        Client gone(d.socket());
        ASSERT_TRUE(gone.sendRaw(json{{"cmd", "calibrate"}, {"what", "projector"}, {"inner", {7, 5}},
                                      {"square", 0.055}, {"dir", recording}}
                                     .dump() +
                                 "\n"));
        const json first = nextCalibrationEvent(events, 10);
        ASSERT_EQ(first.value("stage", ""), "started") << first.dump() << d.log();
        EXPECT_EQ(first.value("method", ""), "graycode") << first.dump();
        EXPECT_EQ(first.value("frames_per_pose", 0), 36) << first.dump();
    }
    const json progress = c.request({{"cmd", "status"}});
    EXPECT_EQ(progress.value("calibrating", ""), "projector") << progress.dump();
    EXPECT_EQ(progress["calibration_progress"].value("method", ""), "graycode") << progress.dump();
    std::vector<std::string> stages;
    int withMissing = 0;
    json r;
    for (json e; (e = nextCalibrationEvent(events, 240)).is_object();) {
        stages.push_back(e.value("stage", ""));
        if (e.contains("missing") && !e["missing"].empty()) ++withMissing;
        if (stages.back() == "pose_taken" || stages.back() == "pose_dropped")
            std::printf("  %s\n", e.value("message", "").c_str());
        if (stages.back() == "stored" || stages.back() == "failed") {
            r = e;
            break;
        }
    }
    ASSERT_EQ(r.value("stage", ""), "stored") << r.dump() << d.log();
    for (const char* stage : {"capturing", "captured", "pose_taken", "solving"})
        EXPECT_NE(std::find(stages.begin(), stages.end(), stage), stages.end()) << stage;
    EXPECT_GT(withMissing, 0);  // it said what was missing
    EXPECT_EQ(r.value("method", ""), "graycode");
    EXPECT_LE(r.value("poses", 99), 12) << r.dump();
    EXPECT_GE(r.value("poses", 0), 8) << r.dump();
    EXPECT_LE(r.value("held_out_mean_px", 9.0), 0.3) << r.dump();
    EXPECT_EQ(r.value("file", ""), file);

    // The stored pair against the truth; the board's own key kept.
    const vision::ProCamPair stored = drivers::loadCalibrationFile(file);
    const sim::PairError e = sim::pairError(truth, stored);
    std::printf("daemon Gray code calibration: %d poses, %d corners, held-out %.3f px; against the truth: "
                "back-projection 0.8-3 m mean %.3f px (worst %.3f), R %.4f deg, t %.2f mm\n",
                r.value("poses", 0), r.value("points", 0), r.value("held_out_mean_px", 0.0), e.backProjectionMeanPx,
                e.backProjectionWorstPx, e.rotationDeg, e.translationMm);
    EXPECT_LE(e.backProjectionMeanPx, 0.3);
    EXPECT_LE(e.rotationDeg, 0.1);
    EXPECT_LE(e.translationMm, 2.0);
    EXPECT_TRUE(stored.camera.K.isApprox(truth.camera.K, 1e-12));  // the camera is not touched
    EXPECT_NE(readAll(file).find("ks-0042"), std::string::npos) << readAll(file);

    // The recorded session solved again offline: the same pair.
    EXPECT_EQ(r.value("recorded", ""), recording);
    ASSERT_EQ(::system(("'" KEYSTONE_BINARY_DIR "/bin/keystone-tool' calibrate-procam --method graycode --captures '" +
                        recording + "' --out '" + dir.path() + "/offline.yml' --json > '" + dir.path() +
                        "/offline.json'")
                           .c_str()),
              0);
    const json offline = json::parse(readAll(dir.path() + "/offline.json"));
    EXPECT_EQ(offline["poses"], r["poses"]);
    EXPECT_EQ(offline["points"], r["points"]);
    EXPECT_NEAR(offline.value("held_out_mean_px", 9.0), r.value("held_out_mean_px", 0.0), 1e-9) << offline.dump();
    const vision::ProCamPair again = drivers::loadCalibrationFile(dir.path() + "/offline.yml");
    EXPECT_LT(Eigen::AngleAxisd(again.R * stored.R.transpose()).angle() * 180 / M_PI, 1e-6);
    EXPECT_LT((again.t - stored.t).norm(), 1e-9);

    Client after(d.socket());
    const json s = after.request({{"cmd", "status"}});
    EXPECT_EQ(s["calibrated"], true) << s.dump();
    EXPECT_FALSE(s.contains("calibrating")) << s.dump();
    EXPECT_EQ(d.terminate(10 * patience()), 0) << d.log();
}

TEST(DaemonLiveCalibration, GrayCodeAbortedWhileThePatternsPlayKeepsTheFile) {
    TempDir dir;
    const std::string state = dir.path() + "/state";
    std::filesystem::create_directories(state);
    // A calibrated board: the old pair, 5 mm off, is what an abort keeps.
    vision::ProCamPair old = sim::defaultPair(320, 240);
    old.t.x() += 0.005;
    const std::string file = state + "/calibration.yml";
    std::ofstream(file) << vision::serializeCalibration(old);
    const std::string before = readAll(file);

    DaemonProcess d(dir.path(), writeConfig(dir.path()));
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client events(d.socket());
    ASSERT_EQ(events.request({{"cmd", "subscribe"}})["ok"], true);
    Client waiting(d.socket());
    ASSERT_TRUE(waiting.sendRaw(R"({"cmd":"calibrate","what":"projector","method":"graycode","inner":[7,5],)"
                                R"("square":0.055})"
                                "\n"));
    json e;
    do e = nextCalibrationEvent(events, 60);
    while (e.is_object() && e.value("stage", "") != "capturing");
    ASSERT_EQ(e.value("stage", ""), "capturing") << e.dump() << d.log();
    Client c(d.socket());
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "projector"}, {"inner", {7, 5}}, {"square", 0.055}})["error"]
                  .value("code", ""),
              "failed");  // one at a time
    std::string out;
    EXPECT_EQ(testing::runKeystonectl(d.socket(), "calibrate abort", &out), 0) << out;
    std::string line;
    ASSERT_TRUE(waiting.readLine(&line, 10 * patience()));
    const json aborted = json::parse(line);
    EXPECT_EQ(aborted["ok"], false) << line;
    EXPECT_NE(aborted["error"].value("message", "").find("aborted"), std::string::npos) << line;
    EXPECT_EQ(readAll(file), before);
    const json s = c.request({{"cmd", "status"}});
    EXPECT_FALSE(s.contains("calibrating")) << s.dump();
    EXPECT_EQ(s["calibrated"], true) << s.dump();
    EXPECT_EQ(d.terminate(10 * patience()), 0) << d.log();
}

}  // namespace
}  // namespace keystone::daemon
