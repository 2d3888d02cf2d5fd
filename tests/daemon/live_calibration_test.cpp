// `calibrate projector` through the daemon's socket on the simulated card
// session (sim scenario "card"): the daemon starts as a new board does,
// with the camera's keys only in calibration.yml, a
// person (the simulator) holds the card at pose after pose, the daemon
// guides on subscribe, solves, stores calibration.yml and tracks with it;
// the stored pair against the rig's truth; the client that started it has
// gone away by then, and the calibration went on. An abort keeps the file
// as it was; bad requests are refused; the recorded session (--record) solves
// offline (keystone-tool calibrate-procam) to the same pair.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>

#include "daemon_test_util.hpp"
#include "drivers/calibration_store.hpp"
#include <opencv2/core/eigen.hpp>
#include "sim/rig.hpp"

namespace keystone::daemon {
namespace {

using nlohmann::json;
using testing::readAll;
using testing::Client;
using testing::DaemonProcess;
using testing::TempDir;
using testing::deadline;
using testing::monotonicSeconds;
using testing::patience;

std::string writeConfig(const std::string& dir) {
    const std::string path = dir + "/keystoned.conf";
    std::ofstream(path) << "[camera]\nsource = \"sim\"\nwidth = 320\nheight = 240\nframe_rate = 30\n"
                           "[sim]\nscenario = \"card\"\npace = \"lockstep\"\n"
                           "[display]\nkind = \"sim-projector\"\nrenderer = \"cpu\"\n"
                           "[content]\npattern = \"checkerboard\"\nwidth = 640\nheight = 360\n"
                           "[calibration]\nsettle_frames = 0\n";
    return path;
}

int runCtl(const std::string& socket, const std::string& args, std::string* out) {
    return testing::runKeystonectl(socket, args, out);
}

// Mean back-projection error of random projector pixels at 0.8 .. 3 m
// through `pair`'s G against where the true rig casts them.
double backProjectionMeanPx(const vision::ProCamPair& truth, const vision::ProCamPair& pair) {
    std::mt19937_64 rng(9);
    std::uniform_real_distribution<double> ux(0, truth.projector.width - 1), uy(0, truth.projector.height - 1),
        depth(0.8, 3.0);
    const Eigen::Matrix<double, 3, 4> G = pair.G();
    double sum = 0;
    const int n = 1000;
    for (int i = 0; i < n; ++i) {
        const Eigen::Vector2d xp(ux(rng), uy(rng));
        const Eigen::Vector3d X = truth.R.transpose() * (depth(rng) * (truth.projector.K.inverse() * xp.homogeneous()) - truth.t);
        const Eigen::Vector3d q = G * X.homogeneous();
        sum += (q.head<2>() / q.z() - xp).norm();
    }
    return sum / n;
}

TEST(DaemonLiveCalibration, CalibratesTheProjectorFromACardAndKeepsTheFileOnAbort) {
    TempDir dir;
    const std::string state = dir.path() + "/state";
    std::filesystem::create_directories(state);
    const vision::ProCamPair truth = sim::defaultPair(320, 240);
    // A new board: calibrate-camera has written the camera's keys, the
    // projector has none yet.
    const std::string file = state + "/calibration.yml";
    {
        cv::FileStorage fs(file, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
        cv::Mat K, dist;
        cv::eigen2cv(truth.camera.K, K);
        const auto& k = truth.camera.distortion;
        dist = (cv::Mat_<double>(1, 5) << k.k1, k.k2, k.p1, k.p2, k.k3);
        fs << "camera_width" << truth.camera.width << "camera_height" << truth.camera.height << "camera_matrix" << K
           << "camera_distortion" << dist;
    }
    const std::string before = readAll(file);

    DaemonProcess d(dir.path(), writeConfig(dir.path()));
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client c(d.socket());
    json s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["calibrated"], false) << s.dump();
    EXPECT_NE(s.value("calibration_error", "").find("camera's keys only"), std::string::npos) << s.dump();
    EXPECT_EQ(readAll(file), before);  // kept, not set aside as corrupt

    // Refused: no card, a silly card, an abort with nothing running, and
    // keystonectl's usage errors.
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "projector"}})["error"]["code"], "bad_request");
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "projector"}, {"card", {0.4, -1}}})["error"]["code"],
              "bad_request");
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "abort"}, {"card", {0.4, 0.3}}})["error"]["code"],
              "bad_request");
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "abort"}})["error"]["code"], "failed");
    std::string out;
    EXPECT_EQ(runCtl(d.socket(), "calibrate projector", &out), 2) << out;
    EXPECT_EQ(runCtl(d.socket(), "calibrate projector --card 0.4", &out), 2) << out;

    // Started, then aborted from another connection: the waiting one is
    // told, the file is as it was.
    Client waiting(d.socket());
    ASSERT_TRUE(waiting.sendRaw(R"({"cmd":"calibrate","what":"projector","card":[0.45,0.32]})"
                                "\n"));
    const double started = deadline(10);
    do s = c.request({{"cmd", "status"}});
    while (s.value("calibrating", "") != "projector" && monotonicSeconds() < started);
    ASSERT_EQ(s.value("calibrating", ""), "projector") << s.dump();
    EXPECT_TRUE(s["calibration_progress"].contains("missing")) << s.dump();
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "projector"}, {"card", {0.45, 0.32}}})["error"]["code"],
              "failed");  // one at a time
    out.clear();
    EXPECT_EQ(runCtl(d.socket(), "calibrate abort", &out), 0) << out;
    std::string line;
    ASSERT_TRUE(waiting.readLine(&line, 10 * patience()));
    const json aborted = json::parse(line);
    EXPECT_EQ(aborted["ok"], false) << line;
    EXPECT_NE(aborted["error"].value("message", "").find("aborted"), std::string::npos) << line;
    EXPECT_EQ(readAll(file), before);
    EXPECT_FALSE(c.request({{"cmd", "status"}}).contains("calibrating"));

    // The whole session, guided on subscribe, started by a client that
    // goes away once it has begun: the calibration goes on to the end and
    // its result comes as the "stored" event.
    Client events(d.socket());
    ASSERT_EQ(events.request({{"cmd", "subscribe"}})["ok"], true);
    const std::string recording = dir.path() + "/session";
    std::vector<std::string> stages;
    int withMissing = 0;
    json r;
    const auto nextEvent = [&](double seconds) {
        const double end = deadline(seconds);
        while (events.readLine(&line, std::max(0.1, end - monotonicSeconds()))) {
            const json e = json::parse(line, nullptr, false);
            if (e.value("event", "") != "calibration") continue;
            stages.push_back(e.value("stage", ""));
            if (e.contains("missing") && !e["missing"].empty()) ++withMissing;
            return e;
        }
        return json();
    };
    {
        Client gone(d.socket());
        ASSERT_TRUE(gone.sendRaw(json{{"cmd", "calibrate"}, {"what", "projector"}, {"card", {0.45, 0.32}},
                                      {"dir", recording}}
                                     .dump() +
                                 "\n"));
        const json first = nextEvent(10);
        ASSERT_TRUE(first.is_object() && first.value("stage", "") == "started") << first.dump() << d.log();
    }
    for (json e; (e = nextEvent(240)).is_object();) {
        if (e.value("stage", "") == "stored" || e.value("stage", "") == "failed") {
            r = e;
            break;
        }
    }
    ASSERT_EQ(r.value("stage", ""), "stored") << r.dump() << d.log();
    EXPECT_EQ(stages.front(), "started");
    EXPECT_NE(std::find(stages.begin(), stages.end(), "pose_taken"), stages.end());
    EXPECT_NE(std::find(stages.begin(), stages.end(), "solving"), stages.end());
    EXPECT_EQ(stages.back(), "stored");
    EXPECT_GT(withMissing, 0);  // it said what was missing

    EXPECT_LE(r.value("poses", 99), 12) << r.dump();
    EXPECT_GE(r.value("poses", 0), 6) << r.dump();
    EXPECT_LT(r.value("held_out_mean_px", 9.0), 0.3) << r.dump();
    EXPECT_EQ(r.value("file", ""), file);

    // The stored pair against the truth.
    const vision::ProCamPair stored = drivers::loadCalibrationFile(file);
    const double mean = backProjectionMeanPx(truth, stored);
    const double angle = Eigen::AngleAxisd(stored.R * truth.R.transpose()).angle() * 180 / M_PI;
    const double dt = (stored.t - truth.t).norm();
    std::printf("daemon calibration: %d poses, held-out %.3f px; against the truth: back-projection 0.8-3 m mean "
                "%.3f px, R %.4f deg, t %.2f mm\n",
                r.value("poses", 0), r.value("held_out_mean_px", 0.0), mean, angle, dt * 1e3);
    EXPECT_LE(mean, 0.3);
    EXPECT_LE(angle, 0.1);
    EXPECT_LE(dt, 0.002);
    EXPECT_TRUE(stored.camera.K.isApprox(truth.camera.K, 1e-12));  // the camera is not touched

    // The recorded session solved again offline: the same result.
    EXPECT_EQ(r.value("recorded", ""), recording);
    out.clear();
    ASSERT_EQ(::system(("'" KEYSTONE_BINARY_DIR "/bin/keystone-tool' calibrate-procam --captures '" + recording +
                        "' --out '" + dir.path() + "/offline.yml' --json > '" + dir.path() + "/offline.json'")
                           .c_str()),
              0);
    const json offline = json::parse(readAll(dir.path() + "/offline.json"));
    EXPECT_EQ(offline["poses"], r["poses"]);
    EXPECT_NEAR(offline.value("held_out_mean_px", 9.0), r.value("held_out_mean_px", 0.0), 0.02) << offline.dump();
    const vision::ProCamPair again = drivers::loadCalibrationFile(dir.path() + "/offline.yml");
    EXPECT_LT(Eigen::AngleAxisd(again.R * stored.R.transpose()).angle() * 180 / M_PI, 0.02);
    EXPECT_LT((again.t - stored.t).norm(), 0.0005);

    // A new connection: `c` sat silent through the session, past the idle
    // timeout.
    Client after(d.socket());
    s = after.request({{"cmd", "status"}});
    EXPECT_EQ(s["calibrated"], true);
    EXPECT_FALSE(s.contains("calibrating")) << s.dump();
    EXPECT_EQ(d.terminate(10 * patience()), 0) << d.log();
}

}  // namespace
}  // namespace keystone::daemon
