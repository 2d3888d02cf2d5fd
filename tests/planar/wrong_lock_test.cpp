// No wrong lock on a fast pan with a hand crossing the frame: the hand, half
// a metre in front of the wall, carries the projector's band shifted along
// the side it crosses by the parallax, a straight green line a few pixels
// outside where the wall puts that side. Each of the tracker's two guards
// alone keeps it from following that line: the first refinement pass's
// narrow search while tracking, and the per-frame jump limit.
#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/core/utility.hpp>

#include "sim/evaluation.hpp"
#include "sim/scenario.hpp"
#include "vision/planar/tracker.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

struct PanRun {
    int tracked = 0, wrong = 0;
    double worstPx = 0;
};

// The envelope's combined fast-pan cell (picam rolling shutter and blur, a
// DLP sequence, a hand, a 4 px frame), over `frames` frames.
PanRun runPan(int frames, void (*adjust)(kv::TrackerConfig*)) {
    cv::setNumThreads(1);
    ks::ScenarioOptions options;
    options.frames = frames;
    options.seed = 7;
    options.effects = "picam,dlp=120,frame_px=4,hand";
    const ks::Scenario scene = ks::makeScenario("pan", options);
    kv::TrackerConfig cfg = ks::trackerConfigFor(scene);
    adjust(&cfg);
    kv::PlanarTracker tracker(scene.rig.pair(), cfg);
    PanRun run;
    for (int i = 0; i < scene.frameCount(); ++i) {
        const kv::TrackResult r = tracker.process(scene.renderFrame(i), scene.timestamp(i));
        if (r.state != kv::TrackState::Tracking || !r.plane) continue;
        ++run.tracked;
        const double e = ks::cornerErrorPx(scene.rig.pair(), *r.plane, scene.truthPlane(i));
        run.worstPx = std::max(run.worstPx, e);
        run.wrong += e > 2.0;
    }
    return run;
}

}  // namespace

TEST(WrongLock, HandOnAFastPanNeverDrivesThePicture) {
    const PanRun run = runPan(30, [](kv::TrackerConfig*) {});
    std::printf("[ figures  ] tracked %d/30, worst corner error %.3f px, wrong %d\n", run.tracked, run.worstPx,
                run.wrong);
    EXPECT_EQ(run.wrong, 0);
    EXPECT_GE(run.tracked, 28);
}

TEST(WrongLock, TheJumpLimitAloneHoldsTheLock) {
    const PanRun run = runPan(30, [](kv::TrackerConfig* c) { c->refine.trackSearchPx = c->refine.searchPx; });
    EXPECT_EQ(run.wrong, 0) << "worst corner error " << run.worstPx << " px";
}

TEST(WrongLock, TheNarrowSearchAloneHoldsTheLock) {
    const PanRun run = runPan(30, [](kv::TrackerConfig* c) { c->maxJumpPx = 1e9; });
    EXPECT_EQ(run.wrong, 0) << "worst corner error " << run.worstPx << " px";
}

// Without either guard the hand takes the side: the sequence is one that
// tests them. The edges are located in the green excess here, as they were
// when the guards were made: located in the luma (which the refinement now
// chooses for this camera's 4:2:0 chroma, RefineConfig::compareEvery) the
// hand's band does not take the side within these 30 frames. The check for
// a frame on two surfaces (vision/planar/broken_frame.hpp) is off too.
TEST(WrongLock, WithoutTheGuardsTheHandTakesASide) {
    const PanRun run = runPan(30, [](kv::TrackerConfig* c) {
        c->refine.trackSearchPx = c->refine.searchPx;
        c->maxJumpPx = 1e9;
        c->refine.compareEvery = 0;
        c->brokenFrame.enabled = false;
    });
    EXPECT_GT(run.wrong, 0);
}
