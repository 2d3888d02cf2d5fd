// The planar tracker beyond its default scene: thin green frames at both
// camera sizes (2.4 camera px), a hand across the frame, green content up to
// the frame's inner edge with a green poster on the wall. What matters
// here: it locks, it is accurate, and it never tracks a wrong line (a
// tracking frame with a corner over 2 px off would drive the picture).
#include <gtest/gtest.h>

#include <opencv2/core/utility.hpp>
#include <string>
#include <tuple>

#include "sim/evaluation.hpp"
#include "tests/planar/scenes.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;
namespace ps = keystone::planar_scenes;

namespace {

struct Figures {
    int judged = 0, tracked = 0, wrong = 0;
    double cornerSum = 0;
    int firstTrackedAfterHand = -1;
    double mean() const { return tracked ? cornerSum / tracked : 1e9; }
};

enum class Overlay { None, Hand, Poster };

// Frames from 10 on are judged; with a hand, it crosses frames 12-21.
Figures runScene(const ks::Scenario& scene, Overlay overlay) {
    cv::setNumThreads(1);
    kv::PlanarTracker tracker(scene.rig.pair(), ks::trackerConfigFor(scene));
    Figures f;
    for (int i = 0; i < scene.frameCount(); ++i) {
        cv::Mat frame = scene.renderFrame(i);
        const bool hand = overlay == Overlay::Hand && i >= 12 && i < 22;
        if (hand) ps::drawHand(&frame, (i - 12) / 10.0);
        if (overlay == Overlay::Poster) ps::drawPoster(&frame);
        const kv::TrackResult r = tracker.process(frame, i / scene.frameRate);
        const bool tracking = r.state == kv::TrackState::Tracking && r.plane;
        if (tracking) {
            const double e = ks::cornerErrorPx(scene.rig.pair(), *r.plane, scene.truthPlane(i));
            EXPECT_LT(e, 2.0) << "wrong lock at frame " << i;
            f.wrong += e >= 2.0;
            if (i >= 10 && !hand) f.cornerSum += e;
        }
        if (overlay == Overlay::Hand && i >= 22 && tracking && f.firstTrackedAfterHand < 0) f.firstTrackedAfterHand = i;
        if (i < 10 || hand) continue;
        ++f.judged;
        f.tracked += tracking;
    }
    return f;
}

}  // namespace

// (scenario, camera width, green_frame_px, corner error gate px)
class ThinFrame : public ::testing::TestWithParam<std::tuple<std::string, int, int, double>> {};

TEST_P(ThinFrame, LocksAndTracks) {
    const auto& [name, width, green, gate] = GetParam();
    const ks::Scenario scene = ps::makeScene(name, width, 30, 2.0, 7, {.greenFramePx = green});
    const Figures f = runScene(scene, Overlay::None);
    EXPECT_GE(f.tracked, f.judged * 98 / 100) << "tracked " << f.tracked << " of " << f.judged;
    EXPECT_LT(f.mean(), gate);
    EXPECT_EQ(f.wrong, 0);
    std::printf("[ figures  ] %s %d green %d: tracked %d/%d, corner error mean %.3f px\n", name.c_str(), width, green,
                f.tracked, f.judged, f.mean());
}

// The frame is about 2.4 camera px wide in each: 4 projector px on the
// 640x480 camera, 8 on the 320x240 one.
INSTANTIATE_TEST_SUITE_P(Widths, ThinFrame,
                         ::testing::Values(std::make_tuple("handheld", 640, 4, 0.15),
                                           std::make_tuple("pan", 320, 8, 0.15)));

TEST(PlanarEnvelope, HandAcrossTheFrameNoWrongLockAndRecovers) {
    const ks::Scenario scene = ps::makeScene("handheld", 640, 30, 2.0, 7, {.greenFramePx = 8});
    const Figures f = runScene(scene, Overlay::Hand);
    EXPECT_EQ(f.wrong, 0);
    ASSERT_GE(f.firstTrackedAfterHand, 22);
    EXPECT_LE(f.firstTrackedAfterHand, 22 + 5);
    EXPECT_GE(f.tracked, f.judged * 98 / 100);
}

TEST(PlanarEnvelope, GreenContentAndPosterLockWithoutAWrongLock) {
    const ks::Scenario scene =
        ps::makeScene("sweep", 640, 30, 2.0, 7, {.greenFramePx = 8, .greenContentToEdge = true});
    const Figures f = runScene(scene, Overlay::Poster);
    EXPECT_EQ(f.wrong, 0);
    EXPECT_GE(f.tracked, f.judged * 98 / 100) << "tracked " << f.tracked << " of " << f.judged;
    EXPECT_LT(f.mean(), 0.05);
    std::printf("[ figures  ] green content + poster: tracked %d/%d, corner error mean %.3f px\n", f.tracked, f.judged,
                f.mean());
}

// What the lock checks see on the true plane with green content to the
// frame's inner edge and a green poster: the true frame must pass them.
TEST(PlanarEnvelope, TheTrueFramePassesTheLockChecksBesideGreen) {
    const ks::Scenario scene =
        ps::makeScene("sweep", 640, 12, 2.0, 7, {.greenFramePx = 8, .greenContentToEdge = true});
    const kv::TrackerConfig cfg = ks::trackerConfigFor(scene);
    kv::RefineConfig rc = cfg.refine;
    rc.greenFramePx = cfg.greenFramePx;
    kv::EdgeRefiner refiner(scene.rig.pair(), rc);
    cv::Mat frame = scene.renderFrame(10);
    ps::drawPoster(&frame);
    const kv::RefineResult r = refiner.refine(frame, kv::PlaneState::fromPlane(scene.truthPlane(10)));
    std::printf("[ figures  ] ok %d fraction %.2f sides %d min side %.2f rms %.3f inliers %d %d %d %d\n", r.ok,
                r.fraction, r.sidesSeen, r.minSideFraction, r.rmsPx, r.sideInliers[0], r.sideInliers[1],
                r.sideInliers[2], r.sideInliers[3]);
    ASSERT_TRUE(r.ok);
    EXPECT_GE(r.sidesSeen, cfg.lockSides);
    EXPECT_GE(r.minSideFraction, cfg.lockSideFraction);
    EXPECT_LE(r.rmsPx, cfg.lockRmsPx);
    EXPECT_LT(ks::cornerErrorPx(scene.rig.pair(), r.state.toPlane(), scene.truthPlane(10)), 0.1);
}
