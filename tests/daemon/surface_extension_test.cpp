// The map beyond the corner grid through the daemon ([surface] extend, on by
// default with one projector; vision/surface/extension.hpp), and `calibrate
// abort` during a surface calibration.
//
// `calibrate surface` on the simulated viewer camera's capture (640x480, a
// concave cylinder of r = 1.2 m, 16x9 board with the pattern's margin
// around it): the stored map must reach beyond the grid and keep the gates
// of the non-planar correction there, against the simulator's truth (what
// the viewer camera sees of each projector pixel, ray cast): every fourth
// mapped projector pixel within 0.5 camera px RMS, 1 px worst over the
// rectangle's interior, over the whole map and over its pixels outside the
// grid alone; the rectangle larger than the largest of the content's aspect
// inside the true grid. Then a triangulated calibration, aborted while it
// waits for the board camera, and one aborted while its photograph is
// being read on the worker: the waiting command and the event say aborted,
// what the worker brings back after the abort is dropped, and the map
// stays byte for byte, in use.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "daemon_test_util.hpp"
#include "sim/checkerboard_cases.hpp"
#include "vision/surface/checkerboard.hpp"
#include "vision/surface/display_area.hpp"
#include "vision/surface/warp_map.hpp"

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

const cv::Size kProjector(854, 480), kContent(640, 360), kInner(16, 9);

bool has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

struct MapError {
    double rms = 0, worst = 0;  // worst: over the rectangle's interior
    int pixels = 0;
};

// Every fourth mapped projector pixel against where the viewer camera sees
// it: all of them, and those outside the corner grid (`grid`, projector px).
void mapError(const sim::CheckerboardCapture& capture, const vision::surface::WarpMap& w, const cv::Rect2d& grid,
              MapError* all, MapError* beyond) {
    const vision::surface::Similarity S = vision::surface::Similarity::fill(w.targetRect, w.content);
    const cv::Rect2d& r = w.targetRect;
    const cv::Rect2d interior(r.x + 0.02 * r.width, r.y + 0.02 * r.height, 0.96 * r.width, 0.96 * r.height);
    double sum = 0, sumBeyond = 0;
    for (int y = 0; y < w.mapX.rows; y += 4)
        for (int x = 0; x < w.mapX.cols; x += 4) {
            const float qx = w.mapX.at<float>(y, x), qy = w.mapY.at<float>(y, x);
            if (qx < 0 || qy < 0) continue;
            const auto seen = capture.projectorToCamera(0, Eigen::Vector2d(x, y));
            if (!seen) continue;
            const Eigen::Vector2d belongs = S.toCamera(Eigen::Vector2d(qx, qy));
            const double d = (*seen - belongs).norm();
            const bool inInterior = interior.contains(cv::Point2d(belongs.x(), belongs.y()));
            sum += d * d;
            ++all->pixels;
            if (inInterior) all->worst = std::max(all->worst, d);
            if (x >= grid.x && x <= grid.br().x && y >= grid.y && y <= grid.br().y) continue;
            sumBeyond += d * d;
            ++beyond->pixels;
            if (inInterior) beyond->worst = std::max(beyond->worst, d);
        }
    all->rms = std::sqrt(sum / std::max(all->pixels, 1));
    beyond->rms = std::sqrt(sumBeyond / std::max(beyond->pixels, 1));
}

// The corner grid's outline as the viewer camera truly sees it, every 4
// projector px along its outer boundary.
std::vector<Eigen::Vector2d> truthOutline(const sim::CheckerboardCapture& capture, const cv::Rect2d& grid) {
    const std::vector<cv::Point2d> box = {grid.tl(), {grid.br().x, grid.y}, grid.br(), {grid.x, grid.br().y}};
    std::vector<Eigen::Vector2d> out;
    for (size_t k = 0; k < 4; ++k) {
        const cv::Point2d a = box[k], b = box[(k + 1) % 4];
        const int steps = static_cast<int>(std::ceil(cv::norm(b - a) / 4));
        for (int s = 0; s < steps; ++s) {
            const cv::Point2d p = a + (b - a) * (static_cast<double>(s) / steps);
            if (const auto seen = capture.projectorToCamera(0, Eigen::Vector2d(p.x, p.y))) out.push_back(*seen);
        }
    }
    return out;
}

// The next calibration event of `stage` on a subscribed client; null when
// none came in time.
json waitStage(Client& events, const std::string& stage, double seconds) {
    std::string line;
    const double end = deadline(seconds);
    while (monotonicSeconds() < end && events.readLine(&line, 1)) {
        const json e = json::parse(line, nullptr, false);
        if (e.value("event", "") == "calibration" && e.value("stage", "") == stage) return e;
    }
    return nullptr;
}

TEST(DaemonSurfaceExtended, MapBeyondTheGridKeepsTheGatesAndAnAbortKeepsIt) {
    TempDir dir;
    const std::string conf = dir.path() + "/keystoned.conf";
    // Two camera frames a second and 30 to settle: a triangulated
    // calibration waits some 15 s for the board camera, time for the abort.
    std::ofstream(conf) << "[camera]\nsource = \"sim\"\nwidth = 320\nheight = 240\nframe_rate = 2\n"
                           "[sim]\nscenario = \"still\"\n"
                           "[display]\nkind = \"headless\"\nrenderer = \"cpu\"\n"
                           "[content]\npattern = \"checkerboard\"\nwidth = 640\nheight = 360\n"
                           "[calibration]\nsettle_frames = 30\n"
                           "[surface]\ninner = \"16x9\"\n";
    DaemonProcess d(dir.path(), conf);
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client events(d.socket());
    ASSERT_EQ(events.request({{"cmd", "subscribe"}})["ok"], true);
    Client c(d.socket());

    json r = c.request({{"cmd", "calibrate"}, {"what", "surface"}}, 60 * patience());
    ASSERT_EQ(r["ok"], true) << r.dump() << d.log();
    EXPECT_FALSE(r.contains("not_extended")) << r.dump();
    EXPECT_GT(r.value("extended_px", 0.0), 20) << r.dump();
    EXPECT_LT(r.value("ring_rms_camera_px", 9.0), 0.5) << r.dump();
    const std::string mapPath = d.stateDir() + "/surface_map.yml";
    const std::string stored = readAll(mapPath);
    const vision::surface::WarpMap map = vision::surface::parseWarpMap(stored, mapPath);
    ASSERT_EQ(map.mapX.size(), kProjector);
    const cv::Rect2d rect = map.targetRect;
    EXPECT_NEAR(rect.width / rect.height, 16.0 / 9.0, 0.005 * 16 / 9);

    // The gates against the simulator's truth, beyond the grid too.
    const sim::CheckerboardCapture capture(sim::viewerRigScene(kProjector, 1));
    const vision::surface::CheckerboardPattern pattern = vision::surface::makeCheckerboardPattern(kProjector, kInner);
    const cv::Rect2d grid(pattern.corners.front(), pattern.corners.back());
    MapError all, beyond;
    mapError(capture, map, grid, &all, &beyond);
    const cv::Rect2d inside = vision::surface::largestAspectRect({truthOutline(capture, grid)}, 16.0 / 9.0);
    std::printf("extended %.1f projector px (ring %.3f px RMS): rectangle %.1f x %.1f px, %.1f%% larger than the "
                "best inside the grid; map %.3f px RMS (%.3f worst) over %d pixels, beyond the grid %.3f px RMS "
                "(%.3f worst) over %d\n",
                r.value("extended_px", 0.0), r.value("ring_rms_camera_px", 0.0), rect.width, rect.height,
                100 * (rect.area() / inside.area() - 1), all.rms, all.worst, all.pixels, beyond.rms, beyond.worst,
                beyond.pixels);
    EXPECT_GT(rect.area(), 1.1 * inside.area());
    EXPECT_GT(all.pixels, 5000);
    EXPECT_LT(all.rms, 0.5);
    EXPECT_LT(all.worst, 1.0);
    EXPECT_GT(beyond.pixels, 1000) << "the map shows content beyond the grid";
    EXPECT_LT(beyond.rms, 0.5);
    EXPECT_LT(beyond.worst, 1.0);

    // A triangulated calibration, aborted while it waits for the board
    // camera (through keystonectl): the waiting request is told, the map
    // stays as it was and in use.
    ASSERT_NE(waitStage(events, "stored", 5), nullptr);
    Client waiting(d.socket());
    ASSERT_TRUE(waiting.sendRaw(json({{"cmd", "calibrate"}, {"what", "surface"}, {"triangulate", true}}).dump() + "\n"));
    const json projecting = waitStage(events, "projecting", 10);
    ASSERT_NE(projecting, nullptr) << d.log();
    EXPECT_EQ(projecting["view"], "triangulated");
    EXPECT_EQ(c.request({{"cmd", "status"}})["calibrating"], "surface");
    std::string out;
    EXPECT_EQ(testing::runKeystonectl(d.socket(), "--timeout " + std::to_string(10 * patience()) + " calibrate abort", &out), 0)
        << out;
    EXPECT_TRUE(has(out, "surface calibration aborted")) << out;
    std::string line;
    ASSERT_TRUE(waiting.readLine(&line, 10 * patience())) << d.log();
    const json answer = json::parse(line, nullptr, false);
    EXPECT_EQ(answer["ok"], false) << line;
    const std::string why = answer["error"].value("message", "");
    EXPECT_TRUE(has(why, "aborted") && has(why, "previous map is kept")) << why;
    EXPECT_NE(waitStage(events, "aborted", 5), nullptr);
    const json s = c.request({{"cmd", "status"}});
    EXPECT_FALSE(s.contains("calibrating")) << s.dump();
    EXPECT_EQ(s["mode"], "surface");
    EXPECT_EQ(s["surface"]["map"], mapPath);
    EXPECT_EQ(readAll(mapPath), stored);
    // Nothing left to abort.
    r = c.request({{"cmd", "calibrate"}, {"what", "abort"}});
    EXPECT_EQ(r["ok"], false) << r.dump();
    EXPECT_TRUE(has(r["error"].value("message", ""), "no calibration is running")) << r.dump();

    // Aborted while its job is on the worker: the photograph's path is a
    // FIFO, so the job waits in open() until the test writes a good
    // photograph, after the abort. What the job then brings back is
    // dropped: no detection, no new map.
    const std::string fifo = dir.path() + "/photo.fifo";
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    Client waiting2(d.socket());
    ASSERT_TRUE(waiting2.sendRaw(json({{"cmd", "calibrate"}, {"what", "surface"}, {"image", fifo}}).dump() + "\n"));
    ASSERT_NE(waitStage(events, "projecting", 10), nullptr) << d.log();
    r = c.request({{"cmd", "calibrate"}, {"what", "abort"}});
    EXPECT_EQ(r["aborted"], "surface") << r.dump();
    ASSERT_TRUE(waiting2.readLine(&line, 10 * patience())) << d.log();
    EXPECT_TRUE(has(line, "aborted")) << line;
    EXPECT_NE(waitStage(events, "aborted", 5), nullptr);
    std::vector<uchar> png;
    ASSERT_TRUE(cv::imencode(".png", capture.render({pattern.image}, 7), png));
    {
        std::ofstream photo(fifo, std::ios::binary);
        photo.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
    }
    // A calibration that fails at once runs on the worker after that job,
    // so by its reply the job's completion has come back.
    r = c.request({{"cmd", "calibrate"}, {"what", "surface"}, {"image", dir.path() + "/none.png"}}, 30 * patience());
    EXPECT_EQ(r["ok"], false) << r.dump();
    EXPECT_TRUE(has(r["error"].value("message", ""), "none.png")) << r.dump();
    std::vector<std::string> stages;
    while (events.readLine(&line, 1)) {
        const json e = json::parse(line, nullptr, false);
        if (e.value("event", "") == "calibration") stages.push_back(e.value("stage", ""));
        if (stages.size() > 0 && stages.back() == "failed") break;
    }
    EXPECT_EQ(stages, (std::vector<std::string>{"projecting", "failed"}));
    EXPECT_EQ(readAll(mapPath), stored);
    EXPECT_EQ(c.request({{"cmd", "status"}})["mode"], "surface");
}

}  // namespace
}  // namespace keystone::daemon
