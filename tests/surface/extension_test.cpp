// The display rectangle and the map beyond the checkerboard's corner grid
// (vision/surface/extension.hpp): where the fit is shown to extrapolate (the
// held-out outer ring), the rectangle grows into the projector's margin and
// the map keeps the viewer-camera gates there, against the simulator's ray
// casting: every third projector pixel within 0.5 camera px RMS, 1 px worst
// over the rectangle's interior, beyond the grid as well as inside it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "sim/scenario.hpp"
#include "tests/surface/fit_rig.hpp"
#include "vision/surface/checkerboard.hpp"
#include "vision/surface/display_area.hpp"
#include "vision/surface/surface_fit.hpp"
#include "vision/surface/virtual_viewer.hpp"

namespace keystone::vision::surface {
namespace {

using testing::Shape;

const cv::Size kProjector(854, 480), kContent(1280, 720), kCamera(1024, 768);

std::vector<cv::Point2d> toCv(const std::vector<Eigen::Vector2d>& v) {
    std::vector<cv::Point2d> out;
    for (const auto& p : v) out.emplace_back(p.x(), p.y());
    return out;
}

struct Extended {
    SurfaceFit fit;
    double rmsPx = 0, interiorMaxPx = 0;        // every mapped pixel
    double beyondRmsPx = 0, beyondMaxPx = 0;    // the pixels outside the grid (max: in the interior)
    int pixels = 0, beyond = 0;
};

Extended run(Shape shape, cv::Size inner, bool extend) {
    const auto scene = testing::makeViewerScene(shape);
    const auto proj = testing::gridCorners(kProjector, inner);
    const auto cam = testing::truthCamera(scene, proj, 0.1, 5);
    SurfaceFitOptions options;
    options.extendBeyondGrid = extend;
    Extended r;
    r.fit = fitSurface({{kProjector, toCv(proj), toCv(cam)}}, inner, kContent, kCamera, options);
    if (!r.fit.ok) return r;
    const cv::Rect2d rect = r.fit.targetRect;
    const Similarity S = Similarity::fill(rect, kContent);
    const cv::Rect2d interior(rect.x + 0.02 * rect.width, rect.y + 0.02 * rect.height, 0.96 * rect.width,
                              0.96 * rect.height);
    const Eigen::Vector2d lo = proj.front(), hi = proj.back();
    const WarpMap& w = r.fit.maps[0];
    double sum = 0, sumBeyond = 0;
    for (int y = 0; y < kProjector.height; y += 3)
        for (int x = 0; x < kProjector.width; x += 3) {
            const float qx = w.mapX.at<float>(y, x), qy = w.mapY.at<float>(y, x);
            if (qx < 0 || qy < 0) continue;
            const auto seen = scene.rig->projectorToCamera(Eigen::Vector2d(x, y), scene.wall);
            if (!seen) continue;
            const Eigen::Vector2d belongs = S.toCamera(Eigen::Vector2d(qx, qy));
            const double e = (*seen - belongs).norm();
            const bool inInterior = interior.contains(cv::Point2d(belongs.x(), belongs.y()));
            sum += e * e;
            ++r.pixels;
            if (inInterior) r.interiorMaxPx = std::max(r.interiorMaxPx, e);
            if (x < lo.x() || x > hi.x() || y < lo.y() || y > hi.y()) {
                sumBeyond += e * e;
                ++r.beyond;
                if (inInterior) r.beyondMaxPx = std::max(r.beyondMaxPx, e);
            }
        }
    r.rmsPx = std::sqrt(sum / std::max(r.pixels, 1));
    r.beyondRmsPx = std::sqrt(sumBeyond / std::max(r.beyond, 1));
    return r;
}

void print(const char* name, const Extended& off, const Extended& on) {
    const GridExtension& e = on.fit.extensions.at(0);
    std::printf("%s: ring held out %.3f px RMS (%.3f worst), extended %.1f projector px; rectangle %.0fx%.0f -> "
                "%.0fx%.0f (%.1f%% larger); map %.3f px RMS (%.3f worst, interior), beyond the grid %d pixels "
                "%.3f px RMS (%.3f worst)\n",
                name, e.ringRmsPx, e.ringMaxPx, e.px, off.fit.targetRect.width, off.fit.targetRect.height,
                on.fit.targetRect.width, on.fit.targetRect.height,
                100 * (on.fit.targetRect.area() / off.fit.targetRect.area() - 1), on.rmsPx, on.interiorMaxPx, on.beyond,
                on.beyondRmsPx, on.beyondMaxPx);
}

TEST(GridExtension, ConcaveCylinderRectangleGrowsAndTheAccuracyHoldsBeyondTheGrid) {
    const Extended off = run(Shape::Cylinder, {19, 13}, false), on = run(Shape::Cylinder, {19, 13}, true);
    ASSERT_TRUE(off.fit.ok && on.fit.ok) << off.fit.reason << on.fit.reason;
    ASSERT_EQ(on.fit.extensions.size(), 1u);
    print("cylinder", off, on);
    const GridExtension& e = on.fit.extensions[0];
    EXPECT_GT(e.px, 20) << e.reason;
    EXPECT_TRUE(off.fit.extensions.empty());
    EXPECT_GT(on.fit.targetRect.area(), 1.1 * off.fit.targetRect.area());
    EXPECT_NEAR(on.fit.targetRect.width / on.fit.targetRect.height, 16.0 / 9.0, 0.005 * 16 / 9);
    EXPECT_GT(on.beyond, 1000) << "the map shows content beyond the grid";
    EXPECT_EQ(off.beyond, 0);
    EXPECT_LT(on.rmsPx, 0.5);
    EXPECT_LT(on.interiorMaxPx, 1.0);
    EXPECT_LT(on.beyondRmsPx, 0.5);
    EXPECT_LT(on.beyondMaxPx, 1.0);
}

TEST(GridExtension, CurtainExtendsOnlyWhereTheFitHolds) {
    const Extended off = run(Shape::Curtain, {28, 21}, false), on = run(Shape::Curtain, {28, 21}, true);
    ASSERT_TRUE(off.fit.ok && on.fit.ok) << off.fit.reason << on.fit.reason;
    print("curtain", off, on);
    const GridExtension& e = on.fit.extensions.at(0);
    if (e.px > 0) {
        EXPECT_LT(on.beyondRmsPx, 0.5);
        EXPECT_LT(on.beyondMaxPx, 1.0);
    } else {
        EXPECT_TRUE(e.ringRmsPx > 0.5 || e.ringMaxPx > 1.0) << "refused with the ring within the gates: " << e.reason;
        EXPECT_EQ(on.fit.targetRect, off.fit.targetRect);
    }
    EXPECT_LT(on.rmsPx, 0.5);
    EXPECT_LT(on.interiorMaxPx, 1.0);
}

// The triangulated mode's corners: the simulated board's own pair (a
// 640x480 camera, the projector 6 cm beside it, sim scenario "screen": 2.2 m
// before a concave cylinder, as `calibrate surface --triangulate` sees it in
// the daemon) triangulates a 16x9 board and a virtual viewer 2.5 m out sees
// it. The narrow baseline turns the detector's noise into depth noise, which
// the viewer sees across its parallax with the projector: its corners are
// three to five times noisier than the board camera's. A refit without the
// ring whose rational weights were free followed that noise and missed the
// ring by 14 px RMS at 0.05 px of noise (60 at 0.1; its denominator near
// zero one square beyond its grid) where the full fit held within 1 px; with
// the full fit's denominator the ring test judges the extrapolation of the
// shape, and where it extends, the map beyond the grid keeps the gates from
// the viewer's position.
TEST(GridExtension, TriangulatedCornersAreJudgedByTheShapeNotTheirNoise) {
    sim::ScenarioOptions o;
    o.frames = 1;
    const sim::Scenario scene = sim::makeScenario("screen", o);
    const ProCamPair& pair = scene.rig.pair();
    const sim::Pose& wall = scene.wallPoses.front();
    const cv::Size projector(pair.projector.width, pair.projector.height), inner(16, 9);
    const CheckerboardPattern pattern = makeCheckerboardPattern(projector, inner);
    const auto hit = [&](const Eigen::Vector2d& xp) {
        const Eigen::Vector3d d =
            (pair.R.transpose() * (pair.projector.K.inverse() * Eigen::Vector3d(xp.x(), xp.y(), 1))).normalized();
        return wall.toCamera(*scene.rig.surface().intersect(wall.toWall(pair.projectorCentre()), wall.R.transpose() * d));
    };
    const cv::Point2d first = pattern.corners.front(), last = pattern.corners.back();
    for (const double noise : {0.02, 0.05}) {
        std::mt19937 rng(3);
        std::normal_distribution<double> gauss(0, noise);
        std::vector<cv::Point2d> board;
        for (const auto& p : pattern.corners) {
            const Eigen::Vector2d c = *scene.rig.projectorToCamera(Eigen::Vector2d(p.x, p.y), wall);
            board.emplace_back(c.x() + gauss(rng), c.y() + gauss(rng));
        }
        const Triangulation t = triangulateCorners(pair, board, pattern.corners);
        ASSERT_TRUE(t.error.empty()) << t.error;
        const VirtualViewer viewer = viewerOnAxis(t.points, 2.5, {1024, 768});
        SurfaceFitOptions options;
        options.extendBeyondGrid = true;
        const SurfaceFit fit = fitSurface({{projector, pattern.corners, viewedCorners(viewer, t.points)}}, inner,
                                          kContent, {1024, 768}, options);
        ASSERT_TRUE(fit.ok) << fit.reason;
        const GridExtension& e = fit.extensions.at(0);
        const Similarity S = Similarity::fill(fit.targetRect, kContent);
        const cv::Rect2d& rect = fit.targetRect;
        const cv::Rect2d interior(rect.x + 0.02 * rect.width, rect.y + 0.02 * rect.height, 0.96 * rect.width,
                                  0.96 * rect.height);
        double sum = 0, worst = 0;
        int beyond = 0;
        for (int y = 0; y < projector.height; y += 3)
            for (int x = 0; x < projector.width; x += 3) {
                const float qx = fit.maps[0].mapX.at<float>(y, x), qy = fit.maps[0].mapY.at<float>(y, x);
                if (qx < 0 || qy < 0 || (x >= first.x && x <= last.x && y >= first.y && y <= last.y)) continue;
                const Eigen::Vector2d belongs = S.toCamera(Eigen::Vector2d(qx, qy));
                const double err = (viewer.project(hit(Eigen::Vector2d(x, y))) - belongs).norm();
                sum += err * err;
                ++beyond;
                if (interior.contains(cv::Point2d(belongs.x(), belongs.y()))) worst = std::max(worst, err);
            }
        std::printf("triangulated, %.2f px noise: ring held out %.3f px RMS (%.3f worst), extended %.1f px; beyond the "
                    "grid %d pixels %.3f px RMS (%.3f worst)\n",
                    noise, e.ringRmsPx, e.ringMaxPx, e.px, beyond, std::sqrt(sum / std::max(beyond, 1)), worst);
        // The refit's miss grows with the noise, not by orders of magnitude.
        EXPECT_LT(e.ringRmsPx, 40 * noise) << e.reason;
        if (noise < 0.03) {
            EXPECT_GT(e.px, 20) << e.reason;
        }
        if (e.px > 0) {
            EXPECT_GT(beyond, 1000);
            EXPECT_LT(std::sqrt(sum / beyond), 0.5);
            EXPECT_LT(worst, 1.0);
        } else {
            EXPECT_EQ(beyond, 0);
        }
    }
}

TEST(GridExtension, NotForSmallGridsOrAGridAtTheEdge) {
    const auto scene = testing::makeViewerScene(Shape::Cylinder);
    for (const auto& [inner, margin] : {std::pair{cv::Size(5, 5), 0.08}, std::pair{cv::Size(10, 7), 0.0}}) {
        const auto proj = testing::gridCorners(kProjector, inner, margin);
        const auto cam = testing::truthCamera(scene, proj);
        const GridExtension e = gridExtension(fitSurfaceMapping(proj, cam, inner), kProjector);
        EXPECT_EQ(e.px, 0) << inner;
        EXPECT_FALSE(e.reason.empty());
    }
}

}  // namespace
}  // namespace keystone::vision::surface
