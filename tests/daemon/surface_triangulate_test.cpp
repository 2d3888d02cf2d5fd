// The triangulated surface calibration through the daemon
// (daemon/surface_triangulate.cpp): on the simulated board pair before a
// still concave screen (sim scenario "screen"), `calibrate surface
// --triangulate` projects the board, takes the board camera's own frame,
// triangulates the corners with the simulator's calibration and fits the map
// for a virtual viewer on the screen's axis. The gate: every third mapped
// projector pixel, ray-cast onto the true screen and projected into the
// virtual viewer the stored map names, lands within 1 px RMS of where its
// content pixel belongs in the undistorted target rectangle. Then the map
// survives a restart, and a calibration that no longer fits the board (the
// projector turned by 1.5 degrees in calibration.yml) fails and keeps it.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <opencv2/core/eigen.hpp>
#include <string>

#include "daemon/config.hpp"
#include "daemon_test_util.hpp"
#include "drivers/calibration_store.hpp"
#include "sim/scenario.hpp"
#include "vision/surface/display_area.hpp"
#include "vision/surface/warp_map.hpp"

namespace keystone::daemon {
namespace {

using nlohmann::json;
using testing::Client;
using testing::DaemonProcess;
using testing::patience;
using testing::readAll;
using testing::TempDir;

constexpr int kCameraWidth = 640, kCameraHeight = 480;

std::string writeConfig(const std::string& dir) {
    const std::string path = dir + "/keystoned.conf";
    std::ofstream(path) << "[camera]\nsource = \"sim\"\nwidth = " << kCameraWidth << "\nheight = " << kCameraHeight
                        << "\nframe_rate = 5\n"
                           "[sim]\nscenario = \"screen\"\n"
                           "[display]\nkind = \"sim-projector\"\nrenderer = \"cpu\"\n"
                           "[content]\npattern = \"checkerboard\"\nwidth = 640\nheight = 360\n"
                           "[surface]\ninner = \"16x9\"\nviewer_distance = 3.0\n";
    return path;
}

bool has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// keystonectl's exit status and output.
int keystonectl(const std::string& socket, const std::string& args, std::string* out) {
    return testing::runKeystonectl(socket, "--timeout " + std::to_string(60 * patience()) + " " + args, out);
}

Eigen::Matrix3d matrix(const cv::FileStorage& fs, const char* key) {
    cv::Mat m;
    fs[key] >> m;
    Eigen::Matrix3d e = Eigen::Matrix3d::Zero();
    if (m.rows == 3 && m.cols == 3) cv::cv2eigen(m, e);
    return e;
}

struct Score {
    int pixels = 0;
    double rms = 0, worst = 0;
};

// The stored map against the simulated screen, as its virtual viewer sees
// it: the screen point each mapped projector pixel lights (ray casting)
// against where its content pixel belongs in target_rect.
Score scoreFromTheViewer(const std::string& yaml, const sim::Scenario& scene) {
    const vision::surface::WarpMap map = vision::surface::parseWarpMap(yaml, "map");
    const cv::FileStorage fs(yaml, cv::FileStorage::READ | cv::FileStorage::MEMORY);
    const Eigen::Matrix3d K = matrix(fs, "viewer_matrix"), R = matrix(fs, "viewer_R");
    cv::Mat c;
    fs["viewer_centre"] >> c;
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    if (c.total() == 3) centre = Eigen::Vector3d(c.at<double>(0), c.at<double>(1), c.at<double>(2));
    const vision::ProCamPair& pair = scene.rig.pair();
    const sim::Pose& wall = scene.wallPoses.front();
    const Eigen::Vector3d o = pair.projectorCentre();
    const Eigen::Matrix3d toRay = pair.R.transpose() * pair.projector.K.inverse();
    const auto S = vision::surface::Similarity::fill(map.targetRect, map.content);
    Score s;
    double sum = 0;
    for (int y = 0; y < map.mapX.rows; y += 3)
        for (int x = 0; x < map.mapX.cols; x += 3) {
            const float qx = map.mapX.at<float>(y, x), qy = map.mapY.at<float>(y, x);
            if (qx < 0 || qy < 0) continue;
            const Eigen::Vector3d d = (toRay * Eigen::Vector3d(x, y, 1)).normalized();
            const auto hit = scene.rig.surface().intersect(wall.toWall(o), wall.R.transpose() * d);
            if (!hit) continue;
            const Eigen::Vector3d v = K * (R * (wall.toCamera(*hit) - centre));
            const double e = (v.hnormalized() - S.toCamera(Eigen::Vector2d(qx, qy))).norm();
            sum += e * e;
            s.worst = std::max(s.worst, e);
            ++s.pixels;
        }
    s.rms = std::sqrt(sum / std::max(s.pixels, 1));
    return s;
}

TEST(DaemonSurfaceTriangulated, MapIsRightFromTheVirtualViewerAndSurvivesABadCalibration) {
    TempDir dir;
    const std::string conf = writeConfig(dir.path());
    DaemonProcess d(dir.path(), conf);
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client c(d.socket());
    // Bad requests: refused by the parser, nothing started.
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "surface"}, {"viewer_distance", 2}})["error"]["code"],
              "bad_request");
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "surface"}, {"triangulate", true}, {"viewer_distance", 0.1}})
                  ["error"]["code"],
              "bad_request");
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "surface"}, {"triangulate", true}, {"camera", "/dev/video0"}})
                  ["error"]["code"],
              "bad_request");

    // The calibration, through keystonectl; --viewer-distance overrides the
    // configured 3 m.
    std::string out;
    ASSERT_EQ(keystonectl(d.socket(), "--json calibrate surface --triangulate --viewer-distance 2.5", &out), 0)
        << out << d.log();
    const json r = json::parse(out, nullptr, false);
    ASSERT_TRUE(r.is_object()) << out;
    EXPECT_EQ(r["mode"], "surface");
    EXPECT_EQ(r["view"], "triangulated");
    EXPECT_EQ(r["viewer_distance_m"], 2.5);
    EXPECT_EQ(r["corners"], 144);
    EXPECT_LT(r.value("rms_gap_mm", 99.0), 2.0) << "the simulator's own calibration: the rays meet";
    const std::string mapPath = d.stateDir() + "/surface_map.yml";
    const std::string stored = readAll(mapPath);

    // The gate, against the simulator's screen.
    sim::ScenarioOptions o;
    o.cameraWidth = kCameraWidth;
    o.cameraHeight = kCameraHeight;
    o.frames = 1;
    const sim::Scenario scene = sim::makeScenario("screen", o);
    const Score score = scoreFromTheViewer(stored, scene);
    std::printf("triangulated through the daemon: %d pixels, %.3f px RMS, %.3f px worst from the virtual viewer; "
                "fit %.3f px RMS at the corners, rays %.2f mm apart RMS; rectangle %s, extended %.1f projector px (ring "
                "%.3f px RMS%s%s)\n",
                score.pixels, score.rms, score.worst, r.value("rms_camera_px", 0.0), r.value("rms_gap_mm", 0.0),
                r["target_rect"].dump().c_str(), r.value("extended_px", 0.0), r.value("ring_rms_camera_px", 0.0),
                r.contains("not_extended") ? ": " : "", r.value("not_extended", "").c_str());
    EXPECT_GT(score.pixels, 854 * 480 / 9 / 4);
    EXPECT_LT(score.rms, 1.0);
    // The viewer stands on the screen's axis: it looks along the wall's
    // normal (the cylinder's, at the middle of the picture) within degrees.
    const cv::FileStorage fs(stored, cv::FileStorage::READ | cv::FileStorage::MEMORY);
    const Eigen::Vector3d axis = matrix(fs, "viewer_R").row(2).transpose();
    const double cosine = axis.dot(scene.wallPoses.front().R.col(2));
    std::printf("the virtual viewer's axis %.2f degrees from the screen's normal\n",
                std::acos(std::min(1.0, cosine)) * 180 / std::numbers::pi);
    EXPECT_GT(cosine, std::cos(10 * std::numbers::pi / 180)) << axis.transpose();

    json s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "surface") << s.dump();
    EXPECT_EQ(s["surface"]["view"], "triangulated");
    EXPECT_EQ(s["surface"]["viewer_distance_m"], 2.5);
    EXPECT_EQ(s["surface"]["rms_camera_px"], r["rms_camera_px"]);
    EXPECT_EQ(WEXITSTATUS(d.terminate(10)), 0);

    // A calibration that no longer describes the board: the projector
    // turned by 1.5 degrees about its x axis. The map comes back from the
    // file, the new calibration fails on the rays' gap and keeps it.
    const std::string calibration = d.stateDir() + "/calibration.yml";
    vision::ProCamPair off = drivers::loadCalibrationFile(calibration);
    off.R = Eigen::AngleAxisd(1.5 * std::numbers::pi / 180, Eigen::Vector3d::UnitX()).toRotationMatrix() * off.R;
    drivers::saveCalibrationFile(calibration, off);
    DaemonProcess again(dir.path(), conf);
    ASSERT_TRUE(again.waitReady(30)) << again.log();
    Client c2(again.socket());
    s = c2.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "surface") << s.dump();
    EXPECT_EQ(s["surface"]["view"], "triangulated");
    EXPECT_EQ(s["surface"]["viewer_distance_m"], 2.5);
    const json failed = c2.request({{"cmd", "calibrate"}, {"what", "surface"}, {"triangulate", true}}, 60 * patience());
    EXPECT_EQ(failed["ok"], false) << failed.dump();
    const std::string why = failed["error"].value("message", "");
    EXPECT_TRUE(has(why, "mm apart")) << why;
    EXPECT_TRUE(has(why, "previous map is kept")) << why;
    EXPECT_EQ(readAll(mapPath), stored);
    s = c2.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "surface");
    EXPECT_EQ(s["surface"]["view"], "triangulated");
    EXPECT_FALSE(s.contains("calibrating"));
    EXPECT_EQ(WEXITSTATUS(again.terminate(10)), 0);
}

TEST(SurfaceTriangulatedConfig, ViewerDistanceIsReadAndChecked) {
    EXPECT_EQ(parseConfig("", "t.conf").surfaceViewerDistanceM, 2.5);
    EXPECT_EQ(parseConfig("[surface]\nviewer_distance = 4\n", "t.conf").surfaceViewerDistanceM, 4.0);
    EXPECT_TRUE(parseConfig("", "t.conf").surfaceExtend);
    EXPECT_FALSE(parseConfig("[surface]\nextend = false\n", "t.conf").surfaceExtend);
    for (const char* bad : {"0.1", "101", "\"far\""}) {
        try {
            parseConfig(std::string("[surface]\nviewer_distance = ") + bad + "\n", "t.conf");
            ADD_FAILURE() << bad << " accepted";
        } catch (const ConfigError& e) {
            EXPECT_TRUE(has(e.what(), "t.conf:2: surface.viewer_distance")) << e.what();
        }
    }
}

}  // namespace
}  // namespace keystone::daemon
