// Two projectors through the daemon's socket ([surface] projectors = 2 on
// the simulated rig): `calibrate surface` shows the board on one projector
// at a time, the simulated viewer camera photographs each, one fit gives
// each projector its own mapping and coverage, one display rectangle over
// their union and the blend masks; the two stored maps then drive the two
// outputs through the renderer. The test holds the result to the gates of
// the non-planar correction against the simulator's truth: every mapped
// projector pixel within 0.5 camera px RMS (1 px worst over the rectangle's
// interior) of where its content pixel belongs, the content's aspect within
// 0.5%, at least 90% of the largest rectangle of that aspect inside the
// union of the corner grids as the viewer sees them, and the luminance of a
// uniform grey, rendered by the daemon and seen by the viewer camera, even
// across the overlap within 2% (the masks off, the overlap is far
// brighter: the measurement can fail).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>

#include <Eigen/Dense>

#include "daemon/config.hpp"
#include "daemon_test_util.hpp"
#include "sim/checkerboard_cases.hpp"
#include "vision/surface/checkerboard.hpp"
#include "vision/surface/display_area.hpp"
#include "vision/surface/warp_map.hpp"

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

// Content as wide as two projectors side by side (8:3): 16:9 content would
// fit inside one projector's coverage, and the union would add nothing.
const cv::Size kProjector(854, 480), kContent(960, 360), kInner(12, 7);
const double kAspect = static_cast<double>(kContent.width) / kContent.height;

uint64_t framesProcessed(Client& c) { return c.request({{"cmd", "status"}}).value("frames_processed", 0ull); }

void waitFrames(Client& c, uint64_t n) {
    const uint64_t start = framesProcessed(c);
    const double end = deadline(10);
    while (framesProcessed(c) < start + n && monotonicSeconds() < end) ::usleep(20000);
}

struct MapError {
    double rms = 0, worst = 0;
    int pixels = 0;
};

// Every fourth projector pixel of the map against where the simulated viewer
// camera sees it.
MapError mapError(const sim::CheckerboardCapture& capture, size_t index, const vision::surface::WarpMap& w) {
    const vision::surface::Similarity S = vision::surface::Similarity::fill(w.targetRect, w.content);
    const cv::Rect2d& r = w.targetRect;
    const cv::Rect2d interior(r.x + 0.02 * r.width, r.y + 0.02 * r.height, 0.96 * r.width, 0.96 * r.height);
    MapError e;
    double sum = 0;
    for (int y = 0; y < w.mapX.rows; y += 4)
        for (int x = 0; x < w.mapX.cols; x += 4) {
            const float qx = w.mapX.at<float>(y, x), qy = w.mapY.at<float>(y, x);
            if (qx < 0 || qy < 0) continue;
            const auto seen = capture.projectorToCamera(index, Eigen::Vector2d(x, y));
            if (!seen) continue;
            const Eigen::Vector2d belongs = S.toCamera(Eigen::Vector2d(qx, qy));
            const double d = (*seen - belongs).norm();
            sum += d * d;
            ++e.pixels;
            if (interior.contains(cv::Point2d(belongs.x(), belongs.y()))) e.worst = std::max(e.worst, d);
        }
    e.rms = std::sqrt(sum / std::max(e.pixels, 1));
    return e;
}

// The corner grid's outline as the viewer camera truly sees it: the
// simulator's projection of the grid's outer boundary, every 4 projector px.
std::vector<Eigen::Vector2d> truthOutline(const sim::CheckerboardCapture& capture, size_t index,
                                          const std::vector<cv::Point2d>& corners) {
    const int cols = kInner.width, rows = kInner.height;
    const auto at = [&](int c, int r) { return corners[static_cast<size_t>(r * cols + c)]; };
    const std::vector<cv::Point2d> box = {at(0, 0), at(cols - 1, 0), at(cols - 1, rows - 1), at(0, rows - 1)};
    std::vector<Eigen::Vector2d> out;
    for (size_t k = 0; k < 4; ++k) {
        const cv::Point2d a = box[k], b = box[(k + 1) % 4];
        const int steps = static_cast<int>(std::ceil(cv::norm(b - a) / 4));
        for (int s = 0; s < steps; ++s) {
            const cv::Point2d p = a + (b - a) * (static_cast<double>(s) / steps);
            if (const auto seen = capture.projectorToCamera(index, Eigen::Vector2d(p.x, p.y))) out.push_back(*seen);
        }
    }
    return out;
}

// The rendered outputs' light as the viewer camera sees it, linear, and the
// worst deviation of its column profile (median over the rectangle's rows)
// from a quadratic trend across the rectangle: the projectors' own smooth
// fall-off (distance, incidence) stays in the trend, a seam does not.
double worstStep(const sim::CheckerboardCapture& flat, const cv::Mat& out0, const cv::Mat& out1, const cv::Rect2d& r) {
    const cv::Mat seen = flat.render({out0, out1}, 3);
    cv::Mat grey, light;
    cv::cvtColor(seen, grey, cv::COLOR_BGR2GRAY);
    grey.convertTo(light, CV_32F, 1.0 / 255);
    cv::pow(light, flat.scene().gamma, light);
    const int x0 = static_cast<int>(std::ceil(r.x + 0.03 * r.width)), x1 = static_cast<int>(r.br().x - 0.03 * r.width);
    const int y0 = static_cast<int>(std::ceil(r.y + 0.05 * r.height)), y1 = static_cast<int>(r.br().y - 0.05 * r.height);
    std::vector<double> xs, profile;
    for (int x = x0; x <= x1; ++x) {
        std::vector<float> v;
        for (int y = y0; y <= y1; ++y) v.push_back(light.at<float>(y, x));
        std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
        xs.push_back((x - 0.5 * (x0 + x1)) / (x1 - x0));
        profile.push_back(v[v.size() / 2]);
    }
    Eigen::MatrixXd A(static_cast<Eigen::Index>(xs.size()), 3);
    Eigen::VectorXd b(static_cast<Eigen::Index>(xs.size()));
    for (size_t i = 0; i < xs.size(); ++i) {
        const auto k = static_cast<Eigen::Index>(i);
        A(k, 0) = 1;
        A(k, 1) = xs[i];
        A(k, 2) = xs[i] * xs[i];
        b(k) = profile[i];
    }
    const Eigen::VectorXd trend = A * A.colPivHouseholderQr().solve(b);
    double worst = 0;
    for (Eigen::Index k = 0; k < trend.size(); ++k) {
        EXPECT_GT(b(k), 0.05) << "a dark column inside the rectangle: the content does not fill it";
        worst = std::max(worst, std::abs(b(k) / trend(k) - 1));
    }
    return worst;
}

TEST(DaemonSurfaceTwoProjectors, CalibratesBothThroughTheSocketAndBlends) {
    TempDir dir;
    const std::string state = dir.path() + "/state";
    const std::string conf = dir.path() + "/keystoned.conf";
    std::ofstream(conf) << "[camera]\nsource = \"sim\"\nwidth = 320\nheight = 240\nframe_rate = 15\n"
                           "[sim]\nscenario = \"still\"\n"
                           "[display]\nkind = \"headless\"\nrenderer = \"cpu\"\n"
                           "[content]\npattern = \"checkerboard\"\nwidth = 960\nheight = 360\n"
                           "[surface]\ninner = \"12x7\"\nprojectors = 2\n";
    DaemonProcess d(dir.path(), conf);
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client events(d.socket());
    ASSERT_EQ(events.request({{"cmd", "subscribe"}})["ok"], true);
    Client c(d.socket());
    EXPECT_EQ(c.request({{"cmd", "status"}})["projectors"], 2);

    // A photograph cannot show each projector's board alone: refused.
    json r = c.request({{"cmd", "calibrate"}, {"what", "surface"}, {"image", dir.path() + "/none.png"}});
    EXPECT_EQ(r["ok"], false) << r.dump();

    r = c.request({{"cmd", "calibrate"}, {"what", "surface"}}, 90 * patience());
    ASSERT_EQ(r["ok"], true) << r.dump() << d.log();
    EXPECT_EQ(r["mode"], "surface");
    ASSERT_EQ(r["projectors"].size(), 2u) << r.dump();
    for (const auto& p : r["projectors"]) EXPECT_LT(p.value("rms_camera_px", 9.0), 0.5) << r.dump();

    // One board per projector, in turn, then one fit.
    std::vector<std::string> stages;
    std::string line;
    const double end = deadline(5);
    while (monotonicSeconds() < end && (stages.empty() || stages.back() != "stored") && events.readLine(&line, 1)) {
        const json e = json::parse(line, nullptr, false);
        if (e.value("event", "") != "calibration") continue;
        stages.push_back(e.value("stage", "") + (e.contains("output") ? std::to_string(e["output"].get<int>()) : ""));
    }
    EXPECT_EQ(stages, (std::vector<std::string>{"projecting0", "detected0", "projecting1", "detected1", "stored"}));

    // Both maps stored, blended, over one rectangle.
    const std::string path0 = state + "/surface_map.yml", path1 = state + "/surface_map.1.yml";
    const vision::surface::WarpMap w0 = vision::surface::parseWarpMap(readAll(path0), path0);
    const vision::surface::WarpMap w1 = vision::surface::parseWarpMap(readAll(path1), path1);
    ASSERT_EQ(w0.mapX.size(), kProjector);
    ASSERT_FALSE(w0.blend.empty());
    ASSERT_FALSE(w1.blend.empty());
    EXPECT_EQ(w0.targetRect, w1.targetRect);
    const cv::Rect2d rect = w0.targetRect;
    EXPECT_NEAR(rect.width / rect.height, kAspect, 0.005 * kAspect);
    json s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "surface") << s.dump();
    EXPECT_EQ(s["surface"]["second"]["map"], path1) << s.dump();
    EXPECT_EQ(s["surface"]["blended"], true);

    // The gates against the simulator's truth.
    const sim::CheckerboardCapture capture(sim::viewerRigScene(kProjector, 2));
    const vision::surface::CheckerboardPattern pattern = vision::surface::makeCheckerboardPattern(kProjector, kInner);
    std::vector<std::vector<Eigen::Vector2d>> outlines;
    for (size_t i = 0; i < 2; ++i) {
        const MapError e = mapError(capture, i, i == 0 ? w0 : w1);
        std::printf("projector %zu: map rms %.3f px, interior worst %.3f px over %d pixels\n", i, e.rms, e.worst,
                    e.pixels);
        EXPECT_GT(e.pixels, 3000);
        EXPECT_LT(e.rms, 0.5) << i;
        EXPECT_LT(e.worst, 1.0) << i;
        outlines.push_back(truthOutline(capture, i, pattern.corners));
    }
    const cv::Rect2d best = vision::surface::largestAspectRect(outlines, kAspect);
    const cv::Rect2d alone = vision::surface::largestAspectRect({outlines[0]}, kAspect);
    std::printf("rectangle %.1f x %.1f px: %.1f%% of the best inside the union of the grids, %.2f times one alone\n",
                rect.width, rect.height, 100 * rect.area() / best.area(), rect.width / alone.width);
    EXPECT_GE(rect.area(), 0.9 * best.area());
    EXPECT_GT(rect.width, 1.3 * alone.width);

    // Uniform grey through both outputs' renderers, blend masks applied.
    ASSERT_TRUE(cv::imwrite(dir.path() + "/grey.png", cv::Mat(kContent, CV_8UC3, cv::Scalar::all(150))));
    ASSERT_EQ(c.request({{"cmd", "content"}, {"image", dir.path() + "/grey.png"}})["ok"], true);
    waitFrames(c, 3);
    r = c.request({{"cmd", "snapshot"}, {"dir", dir.path() + "/snap"}});
    ASSERT_EQ(r["ok"], true) << r.dump();
    const cv::Mat out0 = cv::imread(dir.path() + "/snap/output.png", cv::IMREAD_COLOR);
    const cv::Mat out1 = cv::imread(dir.path() + "/snap/output.1.png", cv::IMREAD_COLOR);
    ASSERT_EQ(out0.size(), kProjector);
    ASSERT_EQ(out1.size(), kProjector);
    // The masks came through the renderer: in the overlap each output is
    // dimmer than its unmasked remap.
    cv::Mat raw0;
    cv::remap(cv::Mat(kContent, CV_8UC3, cv::Scalar::all(150)), raw0, w0.mapX, w0.mapY, cv::INTER_LINEAR);
    raw0.setTo(cv::Scalar::all(0), w0.mapX < 0);
    EXPECT_LT(cv::sum(out0)[1], 0.95 * cv::sum(raw0)[1]);

    // Seen by the viewer camera with its photometry flat (no hot spot,
    // vignetting, room light or noise), so what varies is the projectors'.
    sim::CaptureScene flatScene = sim::viewerRigScene(kProjector, 2);
    for (auto& p : flatScene.projectors) p.hotSpot = 0;
    flatScene.vignetting = 0;
    flatScene.ambient = 0;
    flatScene.noiseSigma = 0;
    const sim::CheckerboardCapture flat(flatScene);
    const double blended = worstStep(flat, out0, out1, rect);
    cv::Mat raw1;
    cv::remap(cv::Mat(kContent, CV_8UC3, cv::Scalar::all(150)), raw1, w1.mapX, w1.mapY, cv::INTER_LINEAR);
    raw1.setTo(cv::Scalar::all(0), w1.mapX < 0);
    const double unblended = worstStep(flat, raw0, raw1, rect);
    std::printf("luminance step across the overlap: %.2f%% blended, %.1f%% without the masks\n", 100 * blended,
                100 * unblended);
    EXPECT_LT(blended, 0.02);
    EXPECT_GT(unblended, 0.2);

    // Both maps survive a restart and drive both outputs again.
    ASSERT_EQ(d.terminate(10 * patience()), 0) << d.log();
    DaemonProcess again(dir.path(), conf);
    ASSERT_TRUE(again.waitReady(30)) << again.log();
    Client c2(again.socket());
    s = c2.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "surface") << s.dump();
    EXPECT_EQ(s["surface"]["second"]["map"], path1) << s.dump();
    // A second map from another calibration is not used.
    ASSERT_EQ(again.terminate(10 * patience()), 0) << again.log();
    vision::surface::WarpMap other = w1;
    other.targetRect.x += 5;
    std::ofstream(path1) << vision::surface::serializeWarpMap(other, 0.1, 0.1);
    DaemonProcess third(dir.path(), conf);
    ASSERT_TRUE(third.waitReady(30)) << third.log();
    Client c3(third.socket());
    s = c3.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "planar") << s.dump();
    EXPECT_NE(s.value("surface_error", "").find("different calibrations"), std::string::npos) << s.dump();
}

}  // namespace
}  // namespace keystone::daemon

namespace keystone::daemon {
namespace {

TEST(SurfaceTwoProjectorsConfig, ProjectorsAndSecondConnectorAreChecked) {
    EXPECT_EQ(parseConfig("[surface]\nprojectors = 2\n", "t.conf").surfaceProjectors, 2);
    EXPECT_THROW(parseConfig("[surface]\nprojectors = 3\n", "t.conf"), ConfigError);
    // The second connector belongs to a KMS display with two projectors,
    // and such a display needs one.
    EXPECT_THROW(parseConfig("[surface]\nprojectors = 2\nsecond_connector = \"HDMI-A-2\"\n", "t.conf"), ConfigError);
    try {
        parseConfig("[display]\nkind = \"kms\"\n[surface]\nprojectors = 2\n", "t.conf");
        ADD_FAILURE() << "no second connector accepted";
    } catch (const ConfigError& e) {
        EXPECT_EQ(e.key(), "surface.second_connector");
    }
    EXPECT_EQ(parseConfig("[display]\nkind = \"kms\"\n[surface]\nprojectors = 2\nsecond_connector = \"HDMI-A-2\"\n", "t.conf")
                  .surfaceSecondConnector,
              "HDMI-A-2");
}

TEST(DaemonSurfaceViewerCamera, AnAbsentCameraFailsAndOtherPathsAreRefused) {
    TempDir dir;
    const std::string conf = dir.path() + "/keystoned.conf";
    std::ofstream(conf) << "[camera]\nsource = \"sim\"\nwidth = 320\nheight = 240\n"
                           "[display]\nkind = \"headless\"\nrenderer = \"cpu\"\n";
    DaemonProcess d(dir.path(), conf);
    ASSERT_TRUE(d.waitReady(30)) << d.log();
    Client c(d.socket());
    json r = c.request({{"cmd", "calibrate"}, {"what", "surface"}, {"camera", "/dev/video-absent"}}, 30 * patience());
    EXPECT_EQ(r["ok"], false) << r.dump();
    EXPECT_NE(r["error"].value("message", "").find("/dev/video-absent"), std::string::npos) << r.dump();
    r = c.request({{"cmd", "calibrate"}, {"what", "surface"}, {"camera", "/etc/passwd"}});
    EXPECT_EQ(r["error"].value("code", ""), "bad_request") << r.dump();
    r = c.request({{"cmd", "calibrate"}, {"what", "surface"}, {"camera", "/dev/video0"}, {"image", "x.png"}});
    EXPECT_EQ(r["error"].value("code", ""), "bad_request") << r.dump();
    // Nothing stored, still planar, still serving.
    const json s = c.request({{"cmd", "status"}});
    EXPECT_EQ(s["mode"], "planar") << s.dump();
    EXPECT_FALSE(s.contains("calibrating"));
}

}  // namespace
}  // namespace keystone::daemon
