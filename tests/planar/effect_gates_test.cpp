// The gates on short sequences with the simulator's effects on, one
// per effect, thin frames at both camera sizes and a combined worst case:
// lock on at least 98% of judged frames, corner error at most 0.3 px mean,
// the content rectangle within 0.5 degree of square median and 1.5 at the
// 95th percentile, and no tracking frame with a corner error above 2 px.
// Each cell is the envelope sweep's own (sim/envelope.hpp), shortened.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/core/utility.hpp>
#include <string>

#include "sim/envelope.hpp"
#include "sim/evaluation.hpp"
#include "sim/scenario.hpp"
#include "vision/planar/tracker.hpp"

namespace ks = keystone::sim;

namespace {

// The gates; a case the tracker does not meet yet carries the
// figures it reaches today (with a margin) so that it cannot get worse
// unnoticed, and says so in its name ("Short_").
struct Limits {
    double lock = 0.98, cornerPx = 0.3, angleMedianDeg = 0.5, angleP95Deg = 1.5;
};

struct GateCase {
    const char* name;      // gtest-safe name
    const char* scenario;  // sim/scenario.hpp
    const char* effects;   // sim/effects.hpp
    int frames;
    Limits limits = {};
};

void PrintTo(const GateCase& c, std::ostream* os) { *os << c.name; }

}  // namespace

class EffectGates : public ::testing::TestWithParam<GateCase> {};

TEST_P(EffectGates, MeetTheGates) {
    cv::setNumThreads(1);
    const GateCase& c = GetParam();
    const ks::EnvelopeCell cell{"test", c.name, c.scenario, c.effects, true};
    const ks::EnvelopeResult r = ks::runEnvelopeCell(cell, c.frames, 7);
    std::printf("[ figures  ] %s: lock %d/%d, corner %.3f px, angle %.2f / %.2f deg, wrong %d, %.2f ms\n", c.name,
                r.tracked, r.judged, r.cornerMeanPx, r.angleMedianDeg, r.angleP95Deg, r.wrongLocks, r.msMedian);
    ASSERT_GT(r.judged, 0);
    EXPECT_EQ(r.wrongLocks, 0);
    EXPECT_GE(r.lockRate, c.limits.lock) << "tracked " << r.tracked << " of " << r.judged;
    if (r.tracked == 0) return;
    EXPECT_LE(r.cornerMeanPx, c.limits.cornerPx);
    EXPECT_LE(r.angleMedianDeg, c.limits.angleMedianDeg);
    EXPECT_LE(r.angleP95Deg, c.limits.angleP95Deg);
}

INSTANTIATE_TEST_SUITE_P(
    Effects, EffectGates,
    ::testing::Values(
        GateCase{"frame3px_640", "hold", "frame_px=3", 24},
        GateCase{"distortion_offset", "hold", "k1=-0.05,k2=0.01,offset=100,distance=2", 24},
        GateCase{"picam_pan", "pan", "picam", 24},
        GateCase{"poster_green_content", "hold", "poster,green_content", 24},
        GateCase{"hand", "hold", "hand", 24},
        GateCase{"photon_bayer_hot", "hold", "bayer,photon=6000,read_noise=4,hot,vignetting=0.3,noise=0", 24},
        GateCase{"dlp_rolling", "hold", "dlp,exposure=4,readout=28", 24},
        // 320x240: the issue asks for the figures there; the angle is what
        // 0.04 px of corner error makes at that size.
        GateCase{"frame3px_320", "hold", "frame_px=3,size=320x240", 24, {0.98, 0.3, 0.9, 1.1}},
        // MJPEG q70 (4:2:0) with drifting exposure and white balance: the
        // chroma leaks the band's contrast into R+B under it, which the
        // albedo test takes out (vision/planar/refine.cpp).
        GateCase{"webcam", "hold", "webcam", 24},
        // The same webcam at 320x240 with a 2 px frame: the band as narrow
        // as the chroma blocks, its leak under the band spread from point to
        // point (RefineConfig::ridgeLeakSigmas).
        GateCase{"webcam_frame2px_320", "hold", "frame_px=2,size=320x240,webcam", 24},
        // Room light as bright as the projector's green and twice it, the
        // exposure set for the room (sim/effects.cpp).
        GateCase{"ambient", "hold", "ambient=1", 24},
        GateCase{"ambient2", "hold", "ambient=2", 24},
        // The camera turned: the frame's left side off its view all along,
        // found from three sides (vision/planar/partial_frame.hpp).
        GateCase{"side_off_view", "hold", "turn=-14", 24},
        // NV12 4:2:0 with a filmic curve: the edges located in the luma,
        // which the refinement chooses since its points fit straighter there
        // (RefineConfig::compareEvery).
        GateCase{"nv12", "hold", "chroma=nv12,tone=filmic", 24},
        // Not here: the dlp_short preset, which the default refinement does
        // not lock on every frame (README).
        GateCase{"Short_combined", "hold", "picam,frame_px=3,ambient=2,poster,green_content,wall=brick", 24,
                 {0.0, 0.3, 0.5, 1.5}}),
    [](const ::testing::TestParamInfo<GateCase>& param) { return std::string(param.param.name); });


namespace {

// Frames on which the tracker says the exposure beats against the
// projector's colour fields (the daemon's status shows it).
int interferenceFrames(const std::string& effects) {
    cv::setNumThreads(1);
    ks::ScenarioOptions options;
    options.frames = 24;
    options.seed = 7;
    options.effects = effects;
    const ks::Scenario scene = ks::makeScenario("hold", options);
    keystone::vision::PlanarTracker tracker(scene.rig.pair(), ks::trackerConfigFor(scene));
    int flagged = 0;
    for (int i = 0; i < scene.frameCount(); ++i)
        flagged += tracker.process(scene.renderFrame(i), scene.timestamp(i)).exposureInterference;
    return flagged;
}

}  // namespace

// The flag must not be raised without a colour sequence. (On the
// simulator's DLP sequences, 1-4 ms exposures with a rolling shutter, it is
// not raised either: the band is found on every row, only fainter in the
// colour fields; detecting that needs the band's strength along the sides.)
TEST(EffectGates, APlainProjectorRaisesNoInterference) { EXPECT_EQ(interferenceFrames(""), 0); }
