// A frame that runs over the edge of the wall onto a recess behind it is on
// two surfaces: no one plane is right for it, and the one a fit finds (the
// right side on the recess pulls it by some 30 degrees of yaw) would drive
// the picture wrong. The tracker must not lock onto it: every frame it
// tracks is within a fraction of a pixel of the wall. Without the check
// (vision/planar/broken_frame.hpp) it locks onto the wrong plane, so the
// sequence is one that tests it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <opencv2/core/utility.hpp>

#include "sim/evaluation.hpp"
#include "sim/scenario.hpp"
#include "vision/planar/tracker.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

struct EdgeRun {
    int tracked = 0, broken = 0;
    double worstPx = 0;
};

// The envelope's cell: the hold scenario, the wall ending at x = 0.8 m.
EdgeRun runWallEdge(int frames, bool check) {
    cv::setNumThreads(1);
    ks::ScenarioOptions options;
    options.frames = frames;
    options.seed = 7;
    options.effects = "wall_edge=0.8";
    const ks::Scenario scene = ks::makeScenario("hold", options);
    kv::TrackerConfig cfg = ks::trackerConfigFor(scene);
    cfg.brokenFrame.enabled = check;
    kv::PlanarTracker tracker(scene.rig.pair(), cfg);
    EdgeRun run;
    for (int i = 0; i < scene.frameCount(); ++i) {
        const kv::TrackResult r = tracker.process(scene.renderFrame(i), scene.timestamp(i));
        run.broken += r.brokenFrame;
        if (r.state != kv::TrackState::Tracking || !r.plane) continue;
        ++run.tracked;
        run.worstPx = std::max(run.worstPx, ks::cornerErrorPx(scene.rig.pair(), *r.plane, scene.truthPlane(i)));
    }
    return run;
}

}  // namespace

TEST(BrokenFrame, OverTheWallsEdgeNoWrongPlaneDrivesThePicture) {
    const EdgeRun run = runWallEdge(16, true);
    std::printf("[ figures  ] tracked %d/16, worst corner error %.3f px\n", run.tracked, run.worstPx);
    EXPECT_LE(run.worstPx, 0.5);
}

TEST(BrokenFrame, WithoutTheCheckTheWrongPlaneLocks) {
    const EdgeRun run = runWallEdge(8, false);
    EXPECT_GT(run.tracked, 0);
    EXPECT_GT(run.worstPx, 1.0);
}
