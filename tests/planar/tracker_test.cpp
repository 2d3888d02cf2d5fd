// The planar pipeline on the simulated rig, against its ground truth: the
// gates of the planar issue on short sequences (the full figures are in the
// benchmarks and the README).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

#include "sim/evaluation.hpp"
#include "sim/scenario.hpp"
#include "vision/planar/tracker.hpp"
#include "vision/rectangle.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

struct RunFigures {
    int frames = 0;
    int judged = 0;         // frames after the first 15
    int tracked = 0;        // of the judged
    std::vector<double> cornerErrors;
    std::vector<double> angleErrors;
    double worstAspect = 0;
    bool alwaysInside = true;
    double worstArea = 1e9;
    std::vector<kv::Plane> planes;  // per frame (empty plane when not tracking)
    // Mean frame-to-frame motion of the content rectangle's corners in
    // projector px: as shown (smoothed), and as the raw tracked plane would
    // put them.
    double jitterShown = 0;
    double jitterRaw = 0;
};

double quadMotion(const kv::Quad2& a, const kv::Quad2& b) {
    double sum = 0;
    for (size_t i = 0; i < 4; ++i) sum += (a[i] - b[i]).norm();
    return sum / 4;
}

// The mutation check (tests/CMakeLists.txt, planar.mutation.*): with
// KEYSTONE_TRACKER_MUTATION set, a part of the tracker is broken through its
// configuration and the accuracy cases must fail. An unknown name exits 0,
// which the mutation tests count as a failure of the check.
// (The frozen filter is checked on ParticleFilter.FloatAndFixedConverge-
// ToTheTruth: these 45-frame scenes did not notice it.)
void applyMutation(kv::TrackerConfig* cfg) {
    const char* env = std::getenv("KEYSTONE_TRACKER_MUTATION");
    if (!env || !*env) return;
    const std::string m = env;
    if (m == "refine-off") {
        cfg->refine.iterations = 0;  // the filter's estimate drives the picture
    } else if (m == "filter-frozen") {
        cfg->filter.sigmaSlope = 0;  // the particles never move
        cfg->filter.sigmaDepth = 0;
        cfg->filter.initSpreadSlope = 0;
        cfg->filter.initSpreadDepth = 0;
        cfg->shiftFilterOntoRefinement = false;
    } else if (m == "smoothing-off") {
        cfg->smoothing.enabled = false;
    } else {
        std::fprintf(stderr, "unknown KEYSTONE_TRACKER_MUTATION '%s'\n", env);
        std::exit(0);
    }
}

RunFigures run(const ks::Scenario& scene, kv::FilterScalar scalar) {
    kv::TrackerConfig cfg = ks::trackerConfigFor(scene);
    cfg.scalar = scalar;
    applyMutation(&cfg);
    kv::PlanarTracker tracker(scene.rig.pair(), cfg);
    RunFigures f;
    f.frames = scene.frameCount();
    std::optional<kv::Quad2> lastShown, lastRaw;
    int moves = 0;
    for (int i = 0; i < scene.frameCount(); ++i) {
        const auto result = tracker.process(scene.renderFrame(i), i / scene.frameRate);
        const kv::Plane truth = scene.truthPlane(i);
        f.planes.push_back(result.plane.value_or(kv::Plane{Eigen::Vector3d::Zero(), 0}));
        if (i < 15) continue;
        ++f.judged;
        if (result.state != kv::TrackState::Tracking || !result.plane || !result.correction) continue;
        ++f.tracked;
        f.cornerErrors.push_back(ks::cornerErrorPx(scene.rig.pair(), *result.plane, truth));
        const auto q = ks::rectangleQuality(scene.rig.pair(), truth, result.correction->prewarp, cfg.contentWidth,
                                            cfg.contentHeight, cfg.greenFramePx);
        EXPECT_TRUE(q.valid) << "frame " << i;
        f.angleErrors.push_back(q.maxAngleErrorDeg);
        f.worstAspect = std::max(f.worstAspect, q.aspectError);
        f.alwaysInside = f.alwaysInside && q.insideProjector;
        f.worstArea = std::min(f.worstArea, q.areaRatio);
        const auto raw = kv::computeCorrection(scene.rig.pair(), *result.plane, cfg.contentWidth, cfg.contentHeight,
                                               cfg.greenFramePx);
        if (raw && lastShown && lastRaw) {
            f.jitterShown += quadMotion(result.correction->projRect, *lastShown);
            f.jitterRaw += quadMotion(raw->projRect, *lastRaw);
            ++moves;
        }
        lastShown = result.correction->projRect;
        lastRaw = raw ? std::optional<kv::Quad2>(raw->projRect) : std::nullopt;
    }
    if (moves) {
        f.jitterShown /= moves;
        f.jitterRaw /= moves;
    }
    return f;
}

double mean(const std::vector<double>& v) {
    return v.empty() ? 1e9 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

double percentile(std::vector<double> v, double p) {
    if (v.empty()) return 1e9;
    std::sort(v.begin(), v.end());
    return v[static_cast<size_t>(std::min<double>(static_cast<double>(v.size() - 1), p * static_cast<double>(v.size())))];
}

}  // namespace

// (scenario, camera width, camera height, noise sigma, gates: corner error
// mean px, angle error median and 95th percentile deg). Each gate is about
// three times the case's own figure (README, "Accuracy gates"), so that a
// tracker a few times worse fails.
struct Gates {
    double cornerMean, angleMedian, angleP95;
};
class PlanarTracking
    : public ::testing::TestWithParam<std::tuple<std::string, int, int, double, Gates>> {};

TEST_P(PlanarTracking, MeetsTheGates) {
    const auto& [name, width, height, noise, gates] = GetParam();
    ks::ScenarioOptions options;
    options.cameraWidth = width;
    options.cameraHeight = height;
    options.frames = 45;
    options.noiseSigma = noise;
    options.seed = 11;
    const ks::Scenario scene = ks::makeScenario(name, options);
    const RunFigures f = run(scene, kv::FilterScalar::Float);

    EXPECT_GE(f.tracked, static_cast<int>(0.98 * f.judged)) << "tracked " << f.tracked << " of " << f.judged;
    EXPECT_LT(mean(f.cornerErrors), gates.cornerMean);
    EXPECT_LT(percentile(f.angleErrors, 0.5), gates.angleMedian);
    EXPECT_LT(percentile(f.angleErrors, 0.95), gates.angleP95);
    // On a still projector the picture must be steadier than the raw
    // tracking: the smoothing removes at least half of its jitter.
    if (name == "still") {
        EXPECT_LT(f.jitterShown, 0.5 * f.jitterRaw) << "raw " << f.jitterRaw;
    }
    EXPECT_LT(f.worstAspect, 0.01);
    EXPECT_TRUE(f.alwaysInside);
    EXPECT_GE(f.worstArea, 0.9);
    std::printf("[ figures  ] %s %dx%d noise %.0f: tracked %d/%d, corner error mean %.3f px, angle median %.2f p95 %.2f "
                "deg, jitter %.3f (raw %.3f) px\n",
                name.c_str(), width, height, noise, f.tracked, f.judged, mean(f.cornerErrors),
                percentile(f.angleErrors, 0.5), percentile(f.angleErrors, 0.95), f.jitterShown, f.jitterRaw);
}

INSTANTIATE_TEST_SUITE_P(Scenes, PlanarTracking,
                         ::testing::Values(std::make_tuple("still", 640, 480, 2.0, Gates{0.033, 0.12, 0.21}),
                                           std::make_tuple("sweep", 640, 480, 2.0, Gates{0.033, 0.45, 0.78}),
                                           std::make_tuple("tremor", 640, 480, 5.0, Gates{0.07, 0.33, 0.6}),
                                           std::make_tuple("handheld", 640, 480, 2.0, Gates{0.036, 0.48, 0.78}),
                                           std::make_tuple("pan", 640, 480, 10.0, Gates{0.12, 0.54, 1.5}),
                                           std::make_tuple("distance", 320, 240, 2.0, Gates{0.05, 0.69, 1.17}),
                                           std::make_tuple("handheld", 320, 240, 5.0, Gates{0.087, 0.9, 1.8}),
                                           std::make_tuple("sweep", 320, 240, 5.0, Gates{0.078, 0.6, 1.7})));

TEST(PlanarTracking, FixedPointAgreesWithFloat) {
    ks::ScenarioOptions options;
    options.frames = 30;
    options.seed = 5;
    const ks::Scenario scene = ks::makeScenario("handheld", options);
    const RunFigures a = run(scene, kv::FilterScalar::Float);
    const RunFigures b = run(scene, kv::FilterScalar::Fixed);
    ASSERT_EQ(a.planes.size(), b.planes.size());
    // Stated tolerance: the two builds' planes put the projector corners
    // within 0.1 camera px of each other on every tracked frame.
    int compared = 0;
    for (size_t i = 15; i < a.planes.size(); ++i) {
        if (a.planes[i].d <= 0 || b.planes[i].d <= 0) continue;
        ++compared;
        EXPECT_LT(ks::cornerErrorPx(scene.rig.pair(), a.planes[i], b.planes[i]), 0.1) << "frame " << i;
    }
    EXPECT_GE(compared, 14);
}

TEST(PlanarTracking, RecoversAfterLosingTheFrame) {
    ks::ScenarioOptions options;
    options.frames = 40;
    const ks::Scenario scene = ks::makeScenario("still", options);
    kv::TrackerConfig cfg = ks::trackerConfigFor(scene);
    kv::PlanarTracker tracker(scene.rig.pair(), cfg);
    const cv::Mat blank(scene.rig.pair().camera.height, scene.rig.pair().camera.width, CV_8UC3, cv::Scalar(60, 60, 60));
    int i = 0;
    for (; i < 10; ++i) tracker.process(scene.renderFrame(i), i / 30.0);
    EXPECT_EQ(tracker.state(), kv::TrackState::Tracking);
    // The projector is covered: no frame in sight. Lock must be declared lost.
    for (int k = 0; k < 5; ++k, ++i) tracker.process(blank, i / 30.0);
    EXPECT_EQ(tracker.state(), kv::TrackState::Searching);
    for (int k = 0; k < 5; ++k, ++i) tracker.process(scene.renderFrame(i), i / 30.0);
    EXPECT_EQ(tracker.state(), kv::TrackState::Tracking);
}
