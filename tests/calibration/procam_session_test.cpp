// The live projector-camera calibration (vision/procam_session.hpp and
// vision/procam_solve.hpp) on the simulated card session (sim "card"): the
// session drives the projector frame by frame while the simulated person
// holds the card at one pose after another, then the solve; the result
// against the rig's truth (issue 14's gates: held-out back-projection at
// 0.8-3 m at most 0.3 px mean, R within 0.1 degree, t within 2 mm, done in
// at most 12 poses).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cstdio>
#include <random>

#include "sim/card_session.hpp"
#include "sim/scenario.hpp"
#include "vision/procam_session.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

struct SessionRun {
    kv::ProCamPair truth;
    std::vector<kv::ProCamView> views;
    std::vector<std::string> events;
    int frames = 0;
    bool complete = false;
};

// The whole session, closed loop: each frame rendered with what the
// session shows.
const SessionRun& session() {
    static const SessionRun run = [] {
        ks::ScenarioOptions o;
        o.frames = 0;
        const ks::Scenario scene = ks::makeScenario("card", o);
        SessionRun r;
        r.truth = scene.rig.pair();
        kv::ProCamSessionOptions so;
        so.settleFrames = 0;  // the simulated camera sees a pattern in the next frame
        kv::ProCamSession s(r.truth.camera, kv::CrossGrid{}, ks::defaultCardSession().cardSize, so);
        for (int i = 0; i < scene.frameCount() && !s.complete(); ++i) {
            const kv::ProCamStep step = s.onFrame(scene.renderFrame(i, s.pattern()));
            ++r.frames;
            if (step.event != kv::ProCamEvent::None) r.events.push_back(step.message);
        }
        r.views = s.views();
        r.complete = s.complete();
        return r;
    }();
    return run;
}

// Back-projection of random projector pixels at random depths (0.8 .. 3 m
// from the projector) through G, against where they are.
double backProjectionMeanPx(const kv::ProCamPair& truth, const Eigen::Matrix<double, 3, 4>& G, double* worst) {
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> ux(0, truth.projector.width - 1), uy(0, truth.projector.height - 1),
        depth(0.8, 3.0);
    double sum = 0;
    *worst = 0;
    const int n = 2000;
    for (int i = 0; i < n; ++i) {
        const Eigen::Vector2d xp(ux(rng), uy(rng));
        const Eigen::Vector3d dirP = truth.projector.K.inverse() * xp.homogeneous();
        const Eigen::Vector3d X = truth.R.transpose() * (depth(rng) * dirP - truth.t);
        const Eigen::Vector3d q = G * X.homogeneous();
        const double e = (q.head<2>() / q.z() - xp).norm();
        sum += e;
        *worst = std::max(*worst, e);
    }
    return sum / n;
}

TEST(ProCamSession, TakesPosesWhenStillAndFinishesWithinTwelve) {
    const SessionRun& r = session();
    for (const auto& e : r.events) std::printf("  %s\n", e.c_str());
    ASSERT_TRUE(r.complete) << "after " << r.frames << " frames, " << r.views.size() << " poses";
    EXPECT_GE(r.views.size(), 6u);
    EXPECT_LE(r.views.size(), 12u);
    for (const auto& v : r.views) EXPECT_GE(v.crosses.size(), 12u);
}

TEST(ProCamSession, MeetsTheAccuracyGates) {
    const SessionRun& r = session();
    ASSERT_TRUE(r.complete);
    std::string why;
    const auto t0 = std::chrono::steady_clock::now();
    const auto sol = kv::solveProCam(r.truth.camera, kv::CrossGrid{}, ks::defaultCardSession().cardSize, r.views, {},
                                     &why);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_TRUE(sol) << why;
    double worst = 0;
    const double mean = backProjectionMeanPx(r.truth, sol->G, &worst);
    const double angle = Eigen::AngleAxisd(sol->pair.R * r.truth.R.transpose()).angle() * 180 / M_PI;
    const double dt = (sol->pair.t - r.truth.t).norm();
    std::printf("%d poses, %d crosses fitted, %d dropped; DLT %.3f px; fit %.3f camera px; held out %d: mean %.3f "
                "px, max %.3f px; truth back-projection 0.8-3 m: mean %.3f px, worst %.3f px; R %.4f deg, t %.2f mm; "
                "fx %.2f (true %.2f) cy %.2f (true %.2f); solve %.0f ms\n",
                sol->views, sol->points, sol->outliers, sol->dltRmsPx, sol->fitRmsCameraPx, sol->heldOut,
                sol->heldOutMeanPx, sol->heldOutMaxPx, mean, worst, angle, dt * 1e3, sol->pair.projector.K(0, 0),
                r.truth.projector.K(0, 0), sol->pair.projector.K(1, 2), r.truth.projector.K(1, 2), ms);
    EXPECT_LE(mean, 0.3);
    EXPECT_LE(angle, 0.1);
    EXPECT_LE(dt, 0.002);
    EXPECT_GT(sol->heldOut, 20);
    EXPECT_LT(sol->heldOutMeanPx, 0.5);
}

TEST(ProCamSession, TooFewPosesAreRefused) {
    const SessionRun& r = session();
    ASSERT_GE(r.views.size(), 1u);
    std::string why;
    EXPECT_FALSE(kv::solveProCam(r.truth.camera, kv::CrossGrid{}, ks::defaultCardSession().cardSize,
                                 {r.views.front()}, {}, &why));
    EXPECT_NE(why.find("fewer than 2"), std::string::npos) << why;
}

}  // namespace
