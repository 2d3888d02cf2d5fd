// The live camera calibration's session (vision/camera_session.hpp) on the
// simulated board session (sim "board"): a printed checkerboard held by
// hand at pose after pose in front of a 320x240 camera, with motion blur
// and noise; the session takes views, says what is missing, completes, and
// calibrateCameraFromViews on its views finds the rig's focal lengths
// (issue 14's gate: within 0.3%).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>

#include "sim/card_session.hpp"
#include "sim/scenario.hpp"
#include "vision/camera_session.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

TEST(CameraSession, TakesStillNovelViewsOfAHeldBoardAndCalibratesTheCamera) {
    ks::ScenarioOptions o;
    o.frames = 0;
    o.cameraWidth = 320;
    o.cameraHeight = 240;
    const ks::Scenario scene = ks::makeScenario("board", o);
    const kv::CameraModel truth = scene.rig.pair().camera;
    const ks::BoardSession board = ks::defaultBoardSession();
    // A guess 15% off, as on a new board.
    kv::CameraModel guess = truth;
    guess.K(0, 0) *= 1.15;
    guess.K(1, 1) *= 1.15;
    guess.distortion = {};
    kv::CameraSession s(guess, board.inner, board.squareMetres, {});
    std::vector<std::string> events;
    const std::vector<std::string> before = s.missing();
    EXPECT_FALSE(before.empty());
    int frames = 0;
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < scene.frameCount() && !s.complete(); ++i) {
        const kv::CameraSessionStep step = s.onFrame(scene.renderFrame(i, cv::Mat(480, 854, CV_8UC3, cv::Scalar::all(0))));
        ++frames;
        if (step.event != kv::CameraSessionEvent::None) events.push_back(step.message);
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    for (const auto& e : events) std::printf("  %s\n", e.c_str());
    std::printf("%d frames (%.1f ms each with the render), %d views\n", frames, ms / frames, s.viewCount());
    ASSERT_TRUE(s.complete()) << ::testing::PrintToString(s.missing());
    EXPECT_TRUE(s.missing().empty() || s.viewCount() == 20);
    const auto result = kv::calibrateCameraFromViews(s.views(), s.imageSize(), board.inner, board.squareMetres);
    const double fx = result.camera.K(0, 0), fy = result.camera.K(1, 1);
    std::printf("fx %.3f (truth %.3f, %.3f%%), fy %.3f (%.3f, %.3f%%), cx %.2f (%.2f), cy %.2f (%.2f), RMS %.3f px, "
                "%zu rejected\n",
                fx, truth.K(0, 0), 100 * (fx / truth.K(0, 0) - 1), fy, truth.K(1, 1), 100 * (fy / truth.K(1, 1) - 1),
                result.camera.K(0, 2), truth.K(0, 2), result.camera.K(1, 2), truth.K(1, 2), result.rmsPx,
                result.rejected.size());
    EXPECT_LE(std::abs(fx / truth.K(0, 0) - 1), 0.003);
    EXPECT_LE(std::abs(fy / truth.K(1, 1) - 1), 0.003);
}

}  // namespace
