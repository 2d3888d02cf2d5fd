// The staleness gates on the simulated rig: the camera knocked by 0.3
// degrees on its mount after calibration (sim knobs knock_yaw, knock_pitch,
// knock_roll) is flagged within 300 frames of hand-held tracking, the
// correctly calibrated rig is not over the same frames, and one refinement
// from the tracked frames brings the picture's accuracy on the wall back to
// within 10% of the correctly calibrated rig's.
//
// Rendering is most of the cost (about 60 ms a frame against 2 for
// tracking), so each scene's frames are rendered once and tracked again
// with the refined pair.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>
#include <vector>

#include "sim/evaluation.hpp"
#include "sim/scenario.hpp"
#include "vision/planar/tracker.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

constexpr int kFrames = 120;  // rendered per scene; the knock is flagged well within them
constexpr int kJudged = 120;  // the picture's accuracy over frames 0 .. kJudged - 1

struct Clip {
    ks::Scenario scene;
    std::vector<cv::Mat> frames;
    double renderMs = 0;
};

Clip render(const std::string& effects) {
    ks::ScenarioOptions o;
    o.frames = kFrames;
    o.seed = 21;
    o.effects = effects;
    Clip c{ks::makeScenario("handheld", o), {}, 0};
    const auto& proj = c.scene.rig.pair().projector;
    const cv::Mat image = ks::composeProjectorImage(c.scene.content, proj.width, proj.height, c.scene.greenFramePx);
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < kFrames; ++i) c.frames.push_back(c.scene.renderFrame(i, image));
    c.renderMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    return c;
}

struct Figures {
    int firstSuspect = -1;  // frame
    int tracked = 0;
    std::vector<double> angleErrors;  // of the picture on the true wall, deg; NaN where not tracking
    kv::DriftEstimate last;
    kv::DriftSamples samples;
    double ms = 0;  // tracking, per frame
};

// Tracks the clip's frames with `pair` as the calibration; the truth is the
// rig's.
Figures run(const Clip& clip, const kv::ProCamPair& pair, int frames) {
    const kv::TrackerConfig cfg = ks::trackerConfigFor(clip.scene);
    kv::PlanarTracker tracker(pair, cfg);
    Figures f;
    const auto start = std::chrono::steady_clock::now();
    const int n = static_cast<int>(clip.frames.size());
    for (int k = 0; k < frames; ++k) {
        // Past the last frame, back through the clip: the same hand-held
        // motion reversed.
        const int i = (k / n) % 2 == 0 ? k % n : n - 1 - k % n;
        const double time = clip.scene.timestamp(k % n) + (k / n) * (clip.scene.timestamp(n - 1) + 1 / clip.scene.frameRate);
        const auto result = tracker.process(clip.frames[static_cast<size_t>(i)], time);
        if (f.firstSuspect < 0 && tracker.drift().estimate().suspect) f.firstSuspect = k;
        if (result.state != kv::TrackState::Tracking || !result.correction) {
            f.angleErrors.push_back(NAN);
            continue;
        }
        ++f.tracked;
        const auto q = ks::rectangleQuality(clip.scene.rig.pair(), clip.scene.truthPlane(i), result.correction->prewarp,
                                            cfg.contentWidth, cfg.contentHeight, cfg.greenFramePx);
        f.angleErrors.push_back(q.maxAngleErrorDeg);
    }
    f.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count() / frames;
    f.last = tracker.drift().estimate();
    f.samples = tracker.drift().samples();
    return f;
}

// Mean angle error over the judged frames (a frame not tracked counts 90).
double meanAngle(const Figures& f) {
    double sum = 0;
    for (int i = 0; i < kJudged; ++i)
        sum += std::isnan(f.angleErrors[static_cast<size_t>(i)]) ? 90 : f.angleErrors[static_cast<size_t>(i)];
    return sum / kJudged;
}

double offTheTruthDeg(const kv::ProCamPair& pair, const kv::ProCamPair& truth) {
    return Eigen::AngleAxisd(pair.R.transpose() * truth.R).angle() * 180 / std::numbers::pi;
}

void print(const char* name, const Figures& f) {
    std::printf("[ figures  ] %s: %d tracked, picture angle error %.3f deg (frames 0-%d); flagged at %d; check over %d "
                "frames: turn (%.3f %.3f %.3f) deg, shift (%.2f %.2f %.2f) mm, chi2 %.0f, residual %.3f px%s; %.1f "
                "ms/frame tracking\n",
                name, f.tracked, meanAngle(f), kJudged - 1, f.firstSuspect, f.last.frames, f.last.turnDeg.x(),
                f.last.turnDeg.y(), f.last.turnDeg.z(), f.last.shiftMm.x(), f.last.shiftMm.y(), f.last.shiftMm.z(),
                f.last.chiSquare, f.last.residualPx, f.last.suspect ? ", suspect" : "", f.ms);
}

// The knock `effects` turns the camera about `axis` (0 x, 1 y, 2 z) by
// `sign` 0.3 degrees in the check's convention. The correctly calibrated
// rig is the same rig with the pair it truly has: tracked over the same
// frames, the same noise, its accuracy is what the refinement must reach.
// It is tracked over the frames forth and back (timestamps going on), 300
// frames of hand-held tracking without rendering more.
void knockIsFlaggedAndRefined(const std::string& effects, int axis, double sign) {
    const Clip knocked = render(effects);
    const kv::ProCamPair& truth = knocked.scene.rig.pair();
    ASSERT_NEAR(offTheTruthDeg(knocked.scene.calibrationPair(), truth), 0.3, 1e-9);
    std::printf("[ figures  ] rendering %.1f ms/frame\n", knocked.renderMs / kFrames);

    const Figures ok = run(knocked, truth, 2 * kFrames);
    print("calibrated", ok);
    EXPECT_EQ(ok.firstSuspect, -1) << "the correctly calibrated rig is flagged";
    EXPECT_LT(ok.last.rotationDeg, 0.03);
    EXPECT_EQ(ok.tracked, 2 * kFrames);

    const Figures stale = run(knocked, knocked.scene.calibrationPair(), kFrames);
    print("knocked", stale);
    ASSERT_GE(stale.firstSuspect, 0) << "the knocked camera is not flagged";
    EXPECT_LT(stale.firstSuspect, 300);
    EXPECT_NEAR(stale.last.turnDeg(axis), sign * 0.3, 0.06);
    EXPECT_GT(meanAngle(stale), 3 * meanAngle(ok));  // the picture is visibly off

    std::string why;
    const auto refined = kv::refineCalibration(stale.samples, kv::TrackerConfig{}.drift, &why);
    ASSERT_TRUE(refined) << why;
    EXPECT_LT(refined->residualAfterPx, 0.8 * refined->residualBeforePx);
    const Figures fixed = run(knocked, refined->pair, kFrames);
    print("refined once", fixed);
    std::printf("[ figures  ] R off the truth %.4f deg stale, %.4f refined once (residual %.3f -> %.3f px, %d poses)\n",
                offTheTruthDeg(knocked.scene.calibrationPair(), truth), offTheTruthDeg(refined->pair, truth),
                refined->residualBeforePx, refined->residualAfterPx, refined->frames);
    EXPECT_LT(offTheTruthDeg(refined->pair, truth), 0.015);
    EXPECT_EQ(fixed.firstSuspect, -1);
    // The gate: after one refinement the picture is as accurate as with the
    // right calibration.
    EXPECT_LE(meanAngle(fixed), 1.1 * meanAngle(ok));
}

}  // namespace

// Each about 8 s of CPU natively, most of it rendering 120 frames.
TEST(CalibrationDriftGate, AKnockedCameraIsFlaggedAndRefinedBackToTheCalibratedAccuracy) {
    knockIsFlaggedAndRefined("knock_yaw=0.3", 1, 1);
}

// A pitch or roll knock moves the top and bottom sides where no plane of
// the pair puts them: the tracker never locks (pitch) or locks on a plane
// far off (roll), and the check judges the frames seen while searching.
TEST(CalibrationDriftGate, APitchKnockIsFlaggedAndRefined) { knockIsFlaggedAndRefined("knock_pitch=0.3", 0, -1); }

TEST(CalibrationDriftGate, ARollKnockIsFlaggedAndRefined) { knockIsFlaggedAndRefined("knock_roll=0.3", 2, 1); }
