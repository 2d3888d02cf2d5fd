// The staleness gates on the simulated rig: the camera knocked by 0.3
// degrees on its mount after calibration (sim knob knock_yaw) is flagged
// within 300 frames of hand-held tracking, the correctly calibrated rig is
// not over the same frames, and the pair refined from the tracked frames
// brings the picture's accuracy on the wall back to within 10% of the
// correctly calibrated rig's.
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

struct Figures {
    int firstSuspect = -1;  // frame
    int tracked = 0;
    std::vector<double> angleErrors;  // of the picture on the true wall, deg, from frame `judgeFrom`
    std::vector<double> aspectErrors;
    kv::DriftEstimate last;
    kv::DriftSamples samples;
    double ms = 0;
};

// Tracks the scene with `pair` as the calibration, `frames` frames from the
// first; the truth is the rig's.
Figures run(const ks::Scenario& scene, const kv::ProCamPair& pair, int frames) {
    const kv::TrackerConfig cfg = ks::trackerConfigFor(scene);
    kv::PlanarTracker tracker(pair, cfg);
    Figures f;
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < frames; ++i) {
        const auto result = tracker.process(scene.renderFrame(i), scene.timestamp(i));
        if (f.firstSuspect < 0 && tracker.drift().estimate().suspect) f.firstSuspect = i;
        if (result.state != kv::TrackState::Tracking || !result.correction) {
            f.angleErrors.push_back(NAN);
            continue;
        }
        ++f.tracked;
        const auto q = ks::rectangleQuality(scene.rig.pair(), scene.truthPlane(i), result.correction->prewarp,
                                            cfg.contentWidth, cfg.contentHeight, cfg.greenFramePx);
        f.angleErrors.push_back(q.maxAngleErrorDeg);
        f.aspectErrors.push_back(q.aspectError);
    }
    f.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    f.last = tracker.drift().estimate();
    f.samples = tracker.drift().samples();
    return f;
}

// Mean angle error over frames [from, to) (a frame not tracked counts 90).
double meanAngle(const Figures& f, int from, int to) {
    double sum = 0;
    for (int i = from; i < to; ++i) sum += std::isnan(f.angleErrors[static_cast<size_t>(i)]) ? 90 : f.angleErrors[static_cast<size_t>(i)];
    return sum / (to - from);
}

double offTheTruthDeg(const kv::ProCamPair& pair, const kv::ProCamPair& truth) {
    return Eigen::AngleAxisd(pair.R.transpose() * truth.R).angle() * 180 / std::numbers::pi;
}

ks::Scenario scene(const std::string& effects, int frames) {
    ks::ScenarioOptions o;
    o.frames = frames;
    o.seed = 21;
    o.effects = effects;
    return ks::makeScenario("handheld", o);
}

void print(const char* name, const Figures& f, int from, int to) {
    std::printf("[ figures  ] %s: %d tracked, picture angle error %.3f deg (frames %d-%d); check over %d frames: turn "
                "(%.3f %.3f %.3f) deg, shift (%.2f %.2f %.2f) mm, chi2 %.0f, residual %.3f px%s; %.1f ms/frame\n",
                name, f.tracked, meanAngle(f, from, to), from, to - 1, f.last.frames, f.last.turnDeg.x(),
                f.last.turnDeg.y(), f.last.turnDeg.z(), f.last.shiftMm.x(), f.last.shiftMm.y(), f.last.shiftMm.z(),
                f.last.chiSquare, f.last.residualPx, f.last.suspect ? ", suspect" : "",
                f.ms / static_cast<double>(f.angleErrors.size()));
}

}  // namespace

// 300 frames of the calibrated rig, 150 of the knocked one (flagged on the
// way), a refinement from them, 120 frames with it, the second round
// (the daemon's, daemon/calibration_refine.cpp) from those, and 120 frames
// with that pair: about 40 s of CPU, most of it rendering.
TEST(CalibrationDriftGate, AKnockedCameraIsFlaggedAndRefinedBackToTheCalibratedAccuracy) {
    const int frames = 300, judged = 120;
    const ks::Scenario good = scene("", frames);
    const ks::Scenario knocked = scene("knock_yaw=0.3", frames);
    const kv::ProCamPair& truth = knocked.rig.pair();
    ASSERT_NEAR(offTheTruthDeg(knocked.calibrationPair(), truth), 0.3, 1e-9);

    const Figures ok = run(good, good.calibrationPair(), frames);
    print("calibrated", ok, 0, judged);
    EXPECT_EQ(ok.firstSuspect, -1) << "the calibrated rig is flagged";
    EXPECT_LT(ok.last.rotationDeg, 0.03);

    const Figures stale = run(knocked, knocked.calibrationPair(), 150);
    print("knocked 0.3 deg", stale, 0, judged);
    std::printf("[ figures  ] knocked: flagged at frame %d\n", stale.firstSuspect);
    ASSERT_GE(stale.firstSuspect, 0) << "the knocked camera is not flagged";
    EXPECT_LT(stale.firstSuspect, frames);
    EXPECT_NEAR(stale.last.turnDeg.y(), 0.3, 0.05);
    EXPECT_GT(meanAngle(stale, 0, judged), 3 * meanAngle(ok, 0, judged));  // the picture is visibly off

    std::string why;
    const kv::DriftConfig config = kv::TrackerConfig{}.drift;
    const auto first = kv::refineCalibration(stale.samples, config, &why);
    ASSERT_TRUE(first) << why;
    EXPECT_LT(first->residualAfterPx, 0.8 * first->residualBeforePx);
    const Figures between = run(knocked, first->pair, judged);
    print("refined once", between, 0, judged);
    EXPECT_FALSE(between.last.suspect);
    const auto second = kv::refineCalibration(between.samples, config, &why);
    ASSERT_TRUE(second) << why;
    const Figures fixed = run(knocked, second->pair, judged);
    print("refined twice", fixed, 0, judged);
    std::printf("[ figures  ] R off the truth: %.4f deg stale, %.4f once (residual %.3f -> %.3f px, %d poses), %.4f "
                "twice (%.3f -> %.3f px)\n",
                offTheTruthDeg(knocked.calibrationPair(), truth), offTheTruthDeg(first->pair, truth),
                first->residualBeforePx, first->residualAfterPx, first->frames, offTheTruthDeg(second->pair, truth),
                second->residualBeforePx, second->residualAfterPx);
    EXPECT_LT(offTheTruthDeg(first->pair, truth), 0.05);
    EXPECT_LT(offTheTruthDeg(second->pair, truth), 0.015);
    // The gate: the picture as accurate as with the right calibration.
    EXPECT_LE(meanAngle(fixed, 0, judged), 1.1 * meanAngle(ok, 0, judged));
}
