// Surface mode through the daemon (daemon/surface_mode.hpp): `calibrate
// surface` on the simulated viewer camera's capture of a curved screen, the
// map it stores, the output it then renders (against cv::remap of the
// content by that map), a failed calibration that keeps the old map, a
// corrupt stored map set aside, mode switching and the status fields.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>

#include "daemon/config.hpp"
#include "daemon_test_util.hpp"
#include "vision/surface/warp_map.hpp"

namespace keystone::daemon {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::readAll;
using testing::Client;
using testing::DaemonProcess;
using testing::TempDir;
using testing::deadline;
using testing::monotonicSeconds;
using testing::patience;

// The simulated board (camera 320x240, projector 854x480), rendered on the
// CPU so the output can be compared with OpenCV's remap.
std::string writeConfig(const std::string& dir, const std::string& surfaceTable, const std::string& renderer = "cpu") {
    const std::string path = dir + "/keystoned.conf";
    std::ofstream(path) << "[camera]\nsource = \"sim\"\nwidth = 320\nheight = 240\nframe_rate = 15\n"
                           "[sim]\nscenario = \"still\"\n"
                           "[display]\nkind = \"headless\"\nrenderer = \"" + renderer + "\"\n"
                           "[content]\npattern = \"checkerboard\"\nwidth = 640\nheight = 360\n"
                           "[surface]\ninner = \"10x6\"\n"
                        << surfaceTable;
    return path;
}

bool has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// Content with detail everywhere, so a misplaced sample shows.
cv::Mat makeContent() {
    cv::Mat c(360, 640, CV_8UC3);
    for (int y = 0; y < c.rows; ++y)
        for (int x = 0; x < c.cols; ++x)
            c.at<cv::Vec3b>(y, x) = {static_cast<uchar>(x * 255 / 639), static_cast<uchar>(y * 255 / 359),
                                     static_cast<uchar>(128 + 100 * std::sin(x * 0.11) * std::cos(y * 0.07))};
    return c;
}

// keystonectl's exit status and output.
int runCtl(const std::string& socket, const std::string& args, std::string* out) {
    return testing::runKeystonectl(socket, "--timeout " + std::to_string(10 * patience()) + " " + args, out);
}

uint64_t framesProcessed(Client& c) { return c.request({{"cmd", "status"}}).value("frames_processed", 0ull); }

void waitFrames(Client& c, uint64_t n) {
    const uint64_t start = framesProcessed(c);
    const double end = deadline(10);
    while (framesProcessed(c) < start + n && monotonicSeconds() < end) ::usleep(20000);
}

TEST(DaemonSurfaceMode, CalibratesRendersTheMapAndKeepsItOnFailure) {
    TempDir dir;
    const std::string state = dir.path() + "/state";
    const std::string conf = writeConfig(dir.path(), "");
    DaemonProcess d(dir.path(), conf);
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client events(d.socket());
    ASSERT_EQ(events.request({{"cmd", "subscribe"}})["ok"], true);
    Client c(d.socket());
    json s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "planar") << s.dump();
    EXPECT_FALSE(s.contains("surface"));
    // No map yet: surface mode is refused.
    json r = c.request({{"cmd", "mode"}, {"mode", "surface"}});
    EXPECT_EQ(r["ok"], false) << r.dump();
    EXPECT_TRUE(has(r["error"].value("message", ""), "calibrate surface")) << r.dump();

    // The calibration: projected board, simulated capture, fit, stored map.
    r = c.request({{"cmd", "calibrate"}, {"what", "surface"}}, 60 * patience());
    ASSERT_EQ(r["ok"], true) << r.dump() << d.log();
    EXPECT_EQ(r["mode"], "surface");
    EXPECT_EQ(r["corners"], 60);
    EXPECT_LT(r.value("rms_camera_px", 9.0), 0.5) << r.dump();
    const json firstRms = r["rms_camera_px"];
    const std::string mapPath = state + "/surface_map.yml";
    EXPECT_EQ(r["map"], mapPath);
    const std::string stored = readAll(mapPath);
    const vision::surface::WarpMap map = vision::surface::parseWarpMap(stored, mapPath);
    ASSERT_EQ(map.mapX.size(), cv::Size(854, 480));
    EXPECT_EQ(map.content, cv::Size(640, 360));
    EXPECT_GT(cv::countNonZero(map.mapX >= 0), 854 * 480 / 4);

    // Progress came as events, in order.
    std::vector<std::string> stages;
    std::string line;
    const double end = deadline(5);
    while (monotonicSeconds() < end && (stages.empty() || stages.back() != "stored") && events.readLine(&line, 1)) {
        const json e = json::parse(line, nullptr, false);
        if (e.value("event", "") == "calibration") stages.push_back(e.value("stage", ""));
    }
    EXPECT_EQ(stages, (std::vector<std::string>{"projecting", "detected", "stored"}));

    s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "surface") << s.dump();
    EXPECT_EQ(s["surface"]["map"], mapPath);
    EXPECT_EQ(s["surface"]["rms_camera_px"], r["rms_camera_px"]);
    EXPECT_EQ(s["surface"]["size"], json({854, 480}));
    EXPECT_FALSE(s.contains("calibrating"));

    // Surface mode renders what the map says: the output is the content
    // remapped, no green frame.
    const cv::Mat content = makeContent();
    ASSERT_TRUE(cv::imwrite(dir.path() + "/content.png", content));
    ASSERT_EQ(c.request({{"cmd", "content"}, {"image", dir.path() + "/content.png"}})["ok"], true);
    waitFrames(c, 3);
    EXPECT_EQ(c.request({{"cmd", "status"}})["state"], "surface");
    ASSERT_EQ(c.request({{"cmd", "snapshot"}, {"dir", dir.path() + "/snap"}})["ok"], true);
    const cv::Mat output = cv::imread(dir.path() + "/snap/output.png", cv::IMREAD_COLOR);
    ASSERT_EQ(output.size(), cv::Size(854, 480));
    cv::Mat expected;
    cv::remap(content, expected, map.mapX, map.mapY, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    expected.setTo(cv::Scalar::all(0), map.mapX < 0);
    cv::Mat diff;
    cv::absdiff(output, expected, diff);
    diff = diff.reshape(1);
    EXPECT_LT(cv::mean(diff)[0], 0.5);
    EXPECT_LT(cv::countNonZero(diff > 3), static_cast<int>(diff.total() / 1000)) << "pixels off by more than 3";
    EXPECT_EQ(output.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0)) << "no green frame in surface mode";

    // A photograph without the board: the calibration fails, says why, and
    // the stored map stays in use.
    ASSERT_TRUE(cv::imwrite(dir.path() + "/grey.png", cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(128))));
    r = c.request({{"cmd", "calibrate"}, {"what", "surface"}, {"image", dir.path() + "/grey.png"}}, 30 * patience());
    EXPECT_EQ(r["ok"], false) << r.dump();
    const std::string why = r["error"].value("message", "");
    EXPECT_TRUE(has(why, "not found")) << why;
    EXPECT_TRUE(has(why, "previous map is kept")) << why;
    EXPECT_EQ(readAll(mapPath), stored);
    s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "surface");
    EXPECT_EQ(s["surface"]["rms_camera_px"], firstRms);

    // Switching: planar runs the tracker again, surface the map.
    r = c.request({{"cmd", "mode"}, {"mode", "planar"}});
    EXPECT_EQ(r["ok"], true) << r.dump();
    waitFrames(c, 2);
    s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "planar");
    EXPECT_NE(s["state"], "surface");
    EXPECT_EQ(s["surface"]["map"], mapPath) << "the map stays loaded";
    EXPECT_EQ(c.request({{"cmd", "mode"}, {"mode", "surface"}})["mode"], "surface");

    // The mode and the map survive a restart.
    EXPECT_EQ(WEXITSTATUS(d.terminate(10)), 0);
    DaemonProcess again(dir.path(), conf);
    ASSERT_TRUE(again.waitReady(30)) << again.log();
    s = Client(again.socket()).request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "surface") << s.dump();
    EXPECT_EQ(s["surface"]["map"], mapPath);
    EXPECT_EQ(WEXITSTATUS(again.terminate(10)), 0);
}

TEST(DaemonSurfaceMode, CorruptMapIsSetAsideAndPlanarModeRuns) {
    TempDir dir;
    const std::string state = dir.path() + "/state";
    fs::create_directories(state);
    std::ofstream(state + "/surface_map.yml") << "%YAML:1.0\nmap_x: [oops\n";
    DaemonProcess d(dir.path(), writeConfig(dir.path(), "mode = \"surface\"\n"));
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client c(d.socket());
    json s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "planar") << s.dump();
    EXPECT_FALSE(s.contains("surface"));
    EXPECT_TRUE(has(s.value("surface_error", ""), "set aside as " + state + "/surface_map.yml.corrupt.1")) << s.dump();
    EXPECT_EQ(readAll(state + "/surface_map.yml.corrupt.1"), "%YAML:1.0\nmap_x: [oops\n");
    EXPECT_FALSE(fs::exists(state + "/surface_map.yml"));
    EXPECT_EQ(c.request({{"cmd", "mode"}, {"mode", "surface"}})["ok"], false);
    // Bad requests are refused by the parser.
    EXPECT_EQ(c.request({{"cmd", "mode"}, {"mode", "curved"}})["error"]["code"], "bad_request");
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "planet"}})["error"]["code"], "bad_request");
    EXPECT_EQ(c.request({{"cmd", "calibrate"}, {"what", "surface"}, {"inner", {2, 9}}})["error"]["code"], "bad_request");
    // keystonectl passes the photograph as a descriptor; a board that is
    // not in it is an error reply (exit 1) that says so.
    const std::string grey = dir.path() + "/grey.png";
    ASSERT_TRUE(cv::imwrite(grey, cv::Mat(240, 320, CV_8UC3, cv::Scalar::all(90))));
    std::string out;
    EXPECT_EQ(runCtl(d.socket(), "calibrate surface --image '" + grey + "' --inner 8x5", &out), 1) << out;
    EXPECT_TRUE(has(out, grey) && has(out, "8x5 inner corners not found")) << out;
    out.clear();
    EXPECT_EQ(runCtl(d.socket(), "calibrate surface --inner 8", &out), 2) << out;
    out.clear();
    EXPECT_EQ(runCtl(d.socket(), "mode planar", &out), 0) << out;
    EXPECT_EQ(out, "planar\n");
    EXPECT_EQ(WEXITSTATUS(d.terminate(10)), 0);
}

TEST(DaemonSurfaceMode, AFitTooPoorIsRefusedAndNothingStored) {
    TempDir dir;
    DaemonProcess d(dir.path(), writeConfig(dir.path(), "max_rms_px = 0.0001\n"));
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client c(d.socket());
    const json r = c.request({{"cmd", "calibrate"}, {"what", "surface"}}, 60 * patience());
    EXPECT_EQ(r["ok"], false) << r.dump();
    EXPECT_TRUE(has(r["error"].value("message", ""), "RMS")) << r.dump();
    EXPECT_FALSE(fs::exists(dir.path() + "/state/surface_map.yml"));
    const json s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "planar");
    EXPECT_NE(s["state"], "surface");
    EXPECT_EQ(WEXITSTATUS(d.terminate(10)), 0);
}

// A map made here (a wave, part of the output left black) stored before the
// start: the GL renderer shows what it says, as OpenCV's remap does.
TEST(DaemonSurfaceMode, AStoredMapDrivesTheGlRenderer) {
    TempDir dir;
    const std::string state = dir.path() + "/state";
    fs::create_directories(state);
    vision::surface::WarpMap map;
    map.content = {640, 360};
    map.targetRect = {10, 20, 160, 90};
    map.mapX.create(480, 854, CV_32F);
    map.mapY.create(480, 854, CV_32F);
    for (int y = 0; y < 480; ++y)
        for (int x = 0; x < 854; ++x) {
            const bool shown = x > 40 && x < 800 && y > 30 && y < 450;
            map.mapX.at<float>(y, x) = shown ? static_cast<float>((x - 40) * 639.0 / 760 + 6 * std::sin(y * 0.05)) : -1;
            map.mapY.at<float>(y, x) = shown ? static_cast<float>((y - 30) * 359.0 / 420 + 4 * std::cos(x * 0.03)) : -1;
        }
    std::ofstream(state + "/surface_map.yml") << vision::surface::serializeWarpMap(map, 0.25, 0.5);
    const cv::Mat content = makeContent();
    ASSERT_TRUE(cv::imwrite(dir.path() + "/content.png", content));
    DaemonProcess d(dir.path(), writeConfig(dir.path(), "mode = \"surface\"\n", "gl"));
    if (!d.waitReady(30)) {
        if (has(d.log(), "display.renderer = \"gl\"")) GTEST_SKIP() << "no GL renderer here: " << d.log();
        FAIL() << d.log();
    }
    Client c(d.socket());
    json s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "surface") << s.dump();
    EXPECT_EQ(s["surface"]["rms_camera_px"], 0.25);
    EXPECT_EQ(s["surface"]["rms_projector_px"], 0.5);
    EXPECT_EQ(s["surface"]["target_rect"], json({10, 20, 160, 90}));
    ASSERT_EQ(c.request({{"cmd", "content"}, {"image", dir.path() + "/content.png"}})["ok"], true);
    waitFrames(c, 3);
    ASSERT_EQ(c.request({{"cmd", "snapshot"}, {"dir", dir.path() + "/snap"}})["ok"], true);
    const cv::Mat output = cv::imread(dir.path() + "/snap/output.png", cv::IMREAD_COLOR);
    ASSERT_EQ(output.size(), cv::Size(854, 480));
    cv::Mat expected, diff;
    cv::remap(content, expected, map.mapX, map.mapY, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    expected.setTo(cv::Scalar::all(0), map.mapX < 0);
    cv::absdiff(output, expected, diff);
    diff = diff.reshape(1);
    EXPECT_LT(cv::mean(diff)[0], 1.0);
    EXPECT_LT(cv::countNonZero(diff > 3), static_cast<int>(diff.total() / 200)) << "pixels off by more than 3";
    EXPECT_EQ(WEXITSTATUS(d.terminate(10)), 0);
}

TEST(SurfaceConfig, ModeMapInnerAndLimitAreReadAndChecked) {
    const Config c = parseConfig("[surface]\nmode = \"surface\"\nmap = \"m.yml\"\ninner = \"12x7\"\nmax_rms_px = 0.5\n", "t.conf");
    EXPECT_TRUE(c.surfaceMode);
    EXPECT_EQ(c.surfaceMap, "m.yml");
    EXPECT_EQ(c.surfaceInnerCols, 12);
    EXPECT_EQ(c.surfaceInnerRows, 7);
    EXPECT_EQ(c.surfaceMaxRmsPx, 0.5);
    EXPECT_FALSE(parseConfig("", "t.conf").surfaceMode);
    const auto error = [](const std::string& text) {
        try {
            parseConfig(text, "t.conf");
        } catch (const ConfigError& e) {
            return std::string(e.what());
        }
        return std::string("no error");
    };
    EXPECT_EQ(error("[surface]\nmode = \"curved\"\n"), "t.conf:2: surface.mode: must be one of planar, surface");
    EXPECT_TRUE(has(error("[surface]\ninner = \"12x\"\n"), "surface.inner: must be \"COLSxROWS\""));
    EXPECT_TRUE(has(error("[surface]\ninner = \"2x9\"\n"), "surface.inner"));
    EXPECT_TRUE(has(error("[surface]\nmax_rms_px = 0\n"), "surface.max_rms_px"));
    EXPECT_TRUE(has(error("[surface]\nmap = \"\"\n"), "surface.map: must not be empty"));
    EXPECT_TRUE(has(error("[surface]\nmodes = 1\n"), "surface.modes: unknown key"));
}

}  // namespace
}  // namespace keystone::daemon
