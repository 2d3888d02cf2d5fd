// The display rectangle and the map beyond the checkerboard's corner grid
// (vision/surface/extension.hpp): where the fit is shown to extrapolate (the
// held-out outer ring), the rectangle grows into the projector's margin and
// the map keeps the viewer-camera gates there, against the simulator's ray
// casting: every third projector pixel within 0.5 camera px RMS, 1 px worst
// over the rectangle's interior, beyond the grid as well as inside it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "tests/surface/fit_rig.hpp"
#include "vision/surface/display_area.hpp"
#include "vision/surface/surface_fit.hpp"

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
