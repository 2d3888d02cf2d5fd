// The calibration check (vision/planar/calibration_drift.hpp) on synthetic
// tracking data: edge points of the green frame cast through a knocked
// camera's true pair onto walls at many poses, with noise, and the planes
// fitted as the tracker fits them, with the pair of the calibration file.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "sim/rig.hpp"
#include "sim/scenario.hpp"
#include "vision/planar/calibration_drift.hpp"
#include "vision/planar/refine.hpp"

namespace kv = keystone::vision;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct Synthetic {
    kv::ProCamPair file;   // what the calibration says
    kv::ProCamPair truth;  // the camera as it is
    std::array<Eigen::Vector3d, 8> lines;
};

Synthetic makeRig(const Eigen::Vector3d& turnDeg, const Eigen::Vector3d& shiftMm) {
    Synthetic s;
    s.file = keystone::sim::defaultPair(640, 480);
    s.truth = kv::turnCamera(s.file, turnDeg * kDeg, shiftMm * 1e-3);
    s.lines = kv::EdgeRefiner(s.file, kv::RefineConfig{}).projectorLines();
    return s;
}

// A wall pose of a hand-held projector: tilted up to 25 degrees, 1.3-2.7 m.
kv::Plane randomWall(std::mt19937_64& rng) {
    std::uniform_real_distribution<double> angle(-25 * kDeg, 25 * kDeg), depth(1.3, 2.7);
    kv::Plane p;
    p.n = (Eigen::AngleAxisd(angle(rng), Eigen::Vector3d::UnitY()) *
           Eigen::AngleAxisd(0.6 * angle(rng), Eigen::Vector3d::UnitX()) * Eigen::Vector3d::UnitZ())
              .normalized();
    p.d = depth(rng);
    return p;
}

// The frame's outer edge seen by the true camera: 96 points a side,
// undistorted camera pixels with Gaussian noise.
std::vector<kv::DriftPoint> framePoints(const Synthetic& s, const kv::Plane& wall, double noisePx, std::mt19937_64& rng) {
    std::normal_distribution<double> noise(0, noisePx);
    const double W = s.truth.projector.width, H = s.truth.projector.height;
    const Eigen::Vector2d corner[4] = {{-0.5, -0.5}, {W - 0.5, -0.5}, {W - 0.5, H - 0.5}, {-0.5, H - 0.5}};
    std::vector<kv::DriftPoint> out;
    for (int side = 0; side < 4; ++side) {
        for (int i = 0; i < 96; ++i) {
            const double a = 0.06 + 0.88 * (i + 0.5) / 96;
            const Eigen::Vector2d xp = (1 - a) * corner[side] + a * corner[(side + 1) % 4];
            Eigen::Vector3d X;
            if (!s.truth.castProjectorRay(xp, wall, &X)) continue;
            const Eigen::Vector2d x = s.truth.camera.projectUndistorted(X) + Eigen::Vector2d(noise(rng), noise(rng));
            if (x.x() < 0 || x.y() < 0 || x.x() > 639 || x.y() > 479) continue;
            out.push_back({x, 2 * side});
        }
    }
    return out;
}

struct Tracked {
    kv::DriftEstimate estimate;
    kv::DriftSamples samples;
};

Tracked track(const Synthetic& s, int frames, double noisePx, uint64_t seed, const kv::DriftConfig& config = {}) {
    std::mt19937_64 rng(seed);
    kv::CalibrationDrift drift(s.file, s.lines, config);
    for (int f = 0; f < frames; ++f) {
        const kv::Plane wall = randomWall(rng);
        const auto points = framePoints(s, wall, noisePx, rng);
        // The tracker's plane: the best fit for the file's pair.
        const kv::PlaneState plane = kv::fitDriftPlane(s.file, s.lines, points, kv::PlaneState::fromPlane(wall));
        drift.add(points, plane);
    }
    return {drift.estimate(), drift.samples()};
}

double angleBetweenDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
    return Eigen::AngleAxisd(a.transpose() * b).angle() / kDeg;
}

}  // namespace

TEST(CalibrationDrift, FlagsAKnockedCameraWithItsTurnAndShift) {
    const Synthetic s = makeRig({0, 0.3, 0}, {0, 1.0, 0});
    const Tracked run = track(s, 150, 0.08, 3);
    const kv::DriftEstimate& e = run.estimate;
    EXPECT_TRUE(e.suspect) << "chi2 " << e.chiSquare << " turn " << e.rotationDeg;
    EXPECT_EQ(e.frames, 150);
    // The shift is small against 0.3 degrees: the linear estimate is close.
    EXPECT_NEAR(e.turnDeg.y(), 0.3, 0.02);
    EXPECT_NEAR(e.turnDeg.x(), 0.0, 0.02);
    EXPECT_NEAR(e.turnDeg.z(), 0.0, 0.02);
    EXPECT_NEAR(e.shiftMm.y(), 1.0, 0.3);
    EXPECT_LT(e.turnSigmaDeg, 0.01);
    EXPECT_GT(e.chiSquare, 1000);
    // What the planes leave is the noise and the pattern the shift removes.
    EXPECT_NEAR(std::sqrt(e.residualPx * e.residualPx - e.explainedPx * e.explainedPx), 0.08, 0.01);
    EXPECT_GT(e.explainedPx, 0.08);
    std::printf("[ figures  ] knocked: turn (%.4f %.4f %.4f) deg +- %.4f, shift (%.3f %.3f %.3f) mm +- %.3f, chi2 %.0f, "
                "residual %.3f px, explained %.3f px\n",
                e.turnDeg.x(), e.turnDeg.y(), e.turnDeg.z(), e.turnSigmaDeg, e.shiftMm.x(), e.shiftMm.y(),
                e.shiftMm.z(), e.shiftSigmaMm, e.chiSquare, e.residualPx, e.explainedPx);
}

TEST(CalibrationDrift, ACorrectCalibrationIsNotFlagged) {
    const Synthetic s = makeRig({0, 0, 0}, {0, 0, 0});
    for (uint64_t seed : {1, 2, 3}) {
        const Tracked run = track(s, 150, 0.08, seed);
        const kv::DriftEstimate& e = run.estimate;
        EXPECT_FALSE(e.suspect) << "seed " << seed << " chi2 " << e.chiSquare;
        EXPECT_LT(e.rotationDeg, 0.02);
        EXPECT_LT(e.translationMm, 0.5);
        // Pure noise: the statistic is chi-square with 5 degrees of freedom.
        EXPECT_LT(e.chiSquare, 25);
    }
}

TEST(CalibrationDrift, NothingIsFlaggedBeforeEnoughFrames) {
    const Synthetic s = makeRig({0, 0.3, 0}, {0, 0, 0});
    const Tracked run = track(s, 40, 0.08, 4);
    EXPECT_FALSE(run.estimate.enough);
    EXPECT_FALSE(run.estimate.suspect);
}

TEST(CalibrationDrift, RefinementRecoversTheTruePair) {
    const Synthetic s = makeRig({0.1, 0.3, -0.15}, {0, 1.0, 0.5});
    const Tracked run = track(s, 200, 0.08, 5);
    std::string why;
    const auto r = kv::refineCalibration(run.samples, kv::DriftConfig{}, &why);
    ASSERT_TRUE(r) << why;
    EXPECT_GE(r->frames, 30);
    EXPECT_LT(angleBetweenDeg(r->pair.R, s.truth.R), 0.01);
    EXPECT_GT(angleBetweenDeg(s.file.R, s.truth.R), 0.3);
    // t up to the unobservable scale: its direction, and its length kept.
    EXPECT_LT(std::acos(std::min(1.0, r->pair.t.normalized().dot(s.truth.t.normalized()))) / kDeg, 0.5);
    EXPECT_NEAR(r->pair.t.norm(), s.file.t.norm(), 1e-9);
    EXPECT_NEAR(r->residualAfterPx, 0.08, 0.015);
    EXPECT_GT(r->residualBeforePx, 1.5 * r->residualAfterPx);
    EXPECT_NEAR(r->turnDeg.y(), 0.3, 0.01);
    std::printf("[ figures  ] refined from %d poses: residual %.3f -> %.3f px, R off by %.4f deg\n", r->frames,
                r->residualBeforePx, r->residualAfterPx, angleBetweenDeg(r->pair.R, s.truth.R));
}

TEST(CalibrationDrift, RefinementRefusesTooFewOrTooAlikePoses) {
    const Synthetic s = makeRig({0, 0.3, 0}, {0, 0, 0});
    std::string why;
    const Tracked few = track(s, 20, 0.08, 6);
    EXPECT_FALSE(kv::refineCalibration(few.samples, kv::DriftConfig{}, &why));
    EXPECT_NE(why.find("wall poses kept"), std::string::npos) << why;
    // One wall, the projector still: a single pose is kept however long.
    std::mt19937_64 rng(7);
    kv::CalibrationDrift drift(s.file, s.lines, kv::DriftConfig{});
    const kv::Plane wall = randomWall(rng);
    for (int f = 0; f < 200; ++f) {
        const auto points = framePoints(s, wall, 0.08, rng);
        drift.add(points, kv::fitDriftPlane(s.file, s.lines, points, kv::PlaneState::fromPlane(wall)));
    }
    EXPECT_LE(drift.samples().frames.size(), 2u);
    EXPECT_FALSE(kv::refineCalibration(drift.samples(), kv::DriftConfig{}, &why));
}

TEST(CalibrationDrift, TheSimulatorsKnockTurnsTheRigAndNotItsCalibration) {
    keystone::sim::ScenarioOptions o;
    o.frames = 2;
    o.effects = "knock_yaw=0.3,knock_y=1";
    const keystone::sim::Scenario s = keystone::sim::makeScenario("still", o);
    const kv::ProCamPair board = keystone::sim::defaultPair(640, 480);
    EXPECT_EQ(s.calibrationPair().R, board.R);
    EXPECT_EQ(s.calibrationPair().t, board.t);
    EXPECT_NEAR(angleBetweenDeg(s.rig.pair().R, board.R), 0.3, 1e-9);
    EXPECT_NEAR((s.rig.pair().t - board.t).norm(), 0.001, 1e-12);
    o.effects = "knock_yaw=20";
    EXPECT_THROW(keystone::sim::makeScenario("still", o), std::invalid_argument);
    o.effects = "";
    EXPECT_FALSE(keystone::sim::makeScenario("still", o).calibration);
}
