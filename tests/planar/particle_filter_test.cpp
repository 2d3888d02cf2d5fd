// The particle filter on synthetic edge maps: the green frame's outer edge
// drawn for a known plane, so the truth is exact.
#include <gtest/gtest.h>

#include <cstdlib>
#include <opencv2/imgproc.hpp>
#include <string>

#include "sim/evaluation.hpp"
#include "sim/rig.hpp"
#include "vision/homography.hpp"
#include "vision/planar/particle_filter.hpp"
#include "vision/planar/tracker.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

// Edge map at `scale` of the camera: the projector image's outer boundary
// through the plane, drawn as a polyline of many points (lens distortion
// bends it), then dilated by one pixel as the tracker does.
cv::Mat edgeMap(const kv::ProCamPair& pair, const kv::Plane& plane, double scale) {
    cv::Mat m = cv::Mat::zeros(static_cast<int>(pair.camera.height * scale), static_cast<int>(pair.camera.width * scale),
                               CV_8UC1);
    const double W = pair.projector.width, H = pair.projector.height;
    const Eigen::Vector2d c[4] = {{-0.5, -0.5}, {W - 0.5, -0.5}, {W - 0.5, H - 0.5}, {-0.5, H - 0.5}};
    std::vector<cv::Point> pts;
    for (int s = 0; s < 4; ++s)
        for (int i = 0; i < 100; ++i) {
            Eigen::Vector3d X;
            pair.castProjectorRay(c[s] + (c[(s + 1) % 4] - c[s]) * (i / 100.0), plane, &X);
            const Eigen::Vector2d p = (pair.camera.project(X).array() + 0.5) * scale - 0.5;
            pts.emplace_back(static_cast<int>(std::lround(p.x())), static_cast<int>(std::lround(p.y())));
        }
    cv::polylines(m, pts, true, cv::Scalar(255));
    cv::dilate(m, m, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
    return m;
}

kv::Plane tilted(double yawDeg, double pitchDeg, double d) {
    const double y = yawDeg * M_PI / 180, p = pitchDeg * M_PI / 180;
    kv::Plane plane;
    plane.n = Eigen::Vector3d(std::sin(y) * std::cos(p), std::sin(p), std::cos(y) * std::cos(p)).normalized();
    plane.d = d;
    return plane;
}

template <typename S>
kv::PlaneState track(const kv::ProCamPair& pair, const kv::Plane& truth, const kv::PlaneState& start, int frames,
                     kv::FilterScore* last) {
    kv::ParticleFilterConfig cfg;
    cfg.particles = 400;
    // The mutation check (tests/CMakeLists.txt, planar.mutation.filter-frozen).
    if (const char* m = std::getenv("KEYSTONE_TRACKER_MUTATION"); m && std::string(m) == "filter-frozen")
        cfg.sigmaSlope = cfg.sigmaDepth = cfg.initSpreadSlope = cfg.initSpreadDepth = 0;
    kv::ParticleFilter<S> pf(pair, cfg);
    const cv::Mat edges = edgeMap(pair, truth, 0.5);
    const kv::EdgeMapView view{edges.data, edges.cols, edges.rows, static_cast<int>(edges.step[0]), 0.5};
    pf.reset(start, 1.0);
    kv::PlaneState estimate = start;
    for (int i = 0; i < frames; ++i) {
        pf.predict();
        *last = pf.update(view);
        estimate = pf.estimate();
        pf.resample();
    }
    return estimate;
}

}  // namespace


TEST(ParticleFilter, TruthScoresHigherThanAWrongPlane) {
    const auto pair = ks::defaultPair(640, 480);
    const kv::Plane truth = tilted(20, -10, 1.8);
    const cv::Mat edges = edgeMap(pair, truth, 0.5);
    const kv::EdgeMapView view{edges.data, edges.cols, edges.rows, static_cast<int>(edges.step[0]), 0.5};
    kv::ParticleFilter<float> pf(pair, {});
    const int atTruth = pf.hitsFor(kv::PlaneState::fromPlane(truth), view);
    EXPECT_GE(atTruth, 4 * pf.config().samplesPerSide * 95 / 100);
    // Camera and projector are rigidly mounted, so planes far apart in
    // state move the frame only a few pixels in the image: the score must
    // still fall clearly once the corners are a few pixels off.
    const kv::Plane wrong = tilted(0, 5, 1.2);
    ASSERT_GT(ks::cornerErrorPx(pair, wrong, truth), 4.0);
    const int off = pf.hitsFor(kv::PlaneState::fromPlane(wrong), view);
    EXPECT_LT(off, atTruth * 6 / 10);
}

TEST(ParticleFilter, FloatAndFixedConvergeToTheTruth) {
    const auto pair = ks::defaultPair(640, 480);
    const kv::Plane truth = tilted(18, 8, 1.7);
    kv::PlaneState start = kv::PlaneState::fromPlane(truth);
    start.p += 0.06;
    start.q -= 0.04;
    start.w *= 0.86;
    // The start must be away from the truth: outside the final gate and
    // hitting few of the edge points, so a filter that does not move fails.
    ASSERT_GT(ks::cornerErrorPx(pair, start.toPlane(), truth), 3.0);
    {
        kv::ParticleFilter<float> probe(pair, {});
        const cv::Mat edges = edgeMap(pair, truth, 0.5);
        const kv::EdgeMapView view{edges.data, edges.cols, edges.rows, static_cast<int>(edges.step[0]), 0.5};
        ASSERT_LT(probe.hitsFor(start, view), probe.hitsFor(kv::PlaneState::fromPlane(truth), view) * 8 / 10);
    }
    kv::FilterScore sf, sq;
    const kv::PlaneState f = track<float>(pair, truth, start, 25, &sf);
    const kv::PlaneState q = track<kv::Q16>(pair, truth, start, 25, &sq);
    // Edge-map resolution is 2 camera px: from 3+ px away the filter gets
    // within its basin, the refinement does the rest.
    EXPECT_LT(ks::cornerErrorPx(pair, f.toPlane(), truth), 1.0);
    EXPECT_LT(ks::cornerErrorPx(pair, q.toPlane(), truth), 1.0);
    EXPECT_GT(sf.best, 0.9);
    EXPECT_GT(sq.best, 0.9);
    // Same random stream, nearly the same arithmetic: the two builds agree.
    EXPECT_LT(ks::cornerErrorPx(pair, f.toPlane(), q.toPlane()), 1.0);
}
