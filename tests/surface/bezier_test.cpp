// The rational Bezier fit against truth mappings: a homography (which the
// rational family holds exactly), a concave cylinder and a curtain seen by a
// viewer camera (ray casting on the simulated rig).
#include <gtest/gtest.h>

#include <cmath>

#include "tests/surface/fit_rig.hpp"
#include "vision/surface/bezier.hpp"
#include "vision/surface/mapping.hpp"

namespace keystone::vision::surface {
namespace {

using testing::Shape;

// RMS of a map against a truth function over a dense set of points inside
// the corner grid (between the corners, not only at them).
template <typename Truth>
double denseRms(const RationalBezierMap& map, const std::vector<Eigen::Vector2d>& corners, Truth truth) {
    Eigen::Vector2d lo = corners[0], hi = lo;
    for (const auto& p : corners) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
    double sum = 0;
    int n = 0;
    for (int j = 0; j <= 40; ++j)
        for (int i = 0; i <= 40; ++i) {
            const Eigen::Vector2d p = lo + (hi - lo).cwiseProduct(Eigen::Vector2d(i / 40.0, j / 40.0));
            sum += (map(p) - truth(p)).squaredNorm();
            ++n;
        }
    return std::sqrt(sum / n);
}

TEST(Bernstein, PartitionOfUnityAndEndpoints) {
    double b[8];
    for (int n = 1; n <= 7; ++n)
        for (double t : {-0.3, 0.0, 0.25, 0.5, 1.0, 1.4}) {
            bernstein(n, t, b);
            double sum = 0;
            for (int i = 0; i <= n; ++i) sum += b[i];
            EXPECT_NEAR(sum, 1.0, 1e-12);
        }
    bernstein(3, 0.0, b);
    EXPECT_DOUBLE_EQ(b[0], 1.0);
    bernstein(3, 0.5, b);
    EXPECT_DOUBLE_EQ(b[1], 3 * 0.125);
}

TEST(RationalBezier, RecoversAHomographyExactly) {
    Eigen::Matrix3d H;
    H << 0.9, 0.12, 40, -0.05, 1.1, 25, 2e-4, -1.5e-4, 1;
    const auto truth = [&](const Eigen::Vector2d& p) { return (H * p.homogeneous()).hnormalized().eval(); };
    const auto proj = testing::gridCorners({854, 480}, {12, 8});
    std::vector<Eigen::Vector2d> cam;
    for (const auto& p : proj) cam.push_back(truth(p));
    for (int degree : {1, 2, 3}) {
        BezierFitOptions o;
        o.degree = degree;
        const BezierFit fit = fitRationalBezierAuto(proj, cam, o);
        EXPECT_LT(fit.rmsPx, 1e-3) << "degree " << degree;
        EXPECT_EQ(fit.map.layout().cellsX, 1);
        EXPECT_LT(denseRms(fit.map, proj, truth), 2e-3) << "degree " << degree;
    }
}

TEST(RationalBezier, CylinderBothDirections) {
    const auto scene = testing::makeViewerScene(Shape::Cylinder);
    const auto proj = testing::gridCorners({854, 480}, {28, 21});
    const auto cam = testing::truthCamera(scene, proj);
    const SurfaceMapping m = fitSurfaceMapping(proj, cam, {28, 21});
    EXPECT_LT(m.rmsCameraPx, 0.05);
    EXPECT_LT(m.rmsProjectorPx, 0.05);
    const auto truth = [&](const Eigen::Vector2d& p) { return *scene.rig->projectorToCamera(p, scene.wall); };
    EXPECT_LT(denseRms(m.camFromProj, proj, truth), 0.1);
    // R o R^-1 is the identity over the grid.
    double worst = 0;
    for (const auto& p : proj) worst = std::max(worst, (m.projFromCam(m.camFromProj(p)) - p).norm());
    EXPECT_LT(worst, 0.2);
}

TEST(RationalBezier, CurtainNeedsPatchesChosenByTheResidual) {
    const auto scene = testing::makeViewerScene(Shape::Curtain);
    const auto proj = testing::gridCorners({854, 480}, {28, 21});
    const auto cam = testing::truthCamera(scene, proj);
    // One patch cannot follow the folds.
    BezierLayout one;
    one.domain = cv::Rect2d(proj.front().x() - 0.5, proj.front().y() - 0.5, proj.back().x() - proj.front().x() + 1,
                            proj.back().y() - proj.front().y() + 1);
    const BezierFit single = fitRationalBezier(proj, cam, one);
    const SurfaceMapping m = fitSurfaceMapping(proj, cam, {28, 21});
    EXPECT_GT(single.rmsPx, 0.5);
    EXPECT_GT(m.cellsCamFromProj, 1);
    EXPECT_LT(m.rmsCameraPx, 0.3);
    EXPECT_LT(m.rmsProjectorPx, 0.35);
    const auto truth = [&](const Eigen::Vector2d& p) { return *scene.rig->projectorToCamera(p, scene.wall); };
    EXPECT_LT(denseRms(m.camFromProj, proj, truth), 0.3);
}

TEST(RationalBezier, DetectorNoiseAveragesOut) {
    const auto scene = testing::makeViewerScene(Shape::Cylinder);
    const auto proj = testing::gridCorners({854, 480}, {28, 21});
    const auto cam = testing::truthCamera(scene, proj, 0.15, 7);
    const SurfaceMapping m = fitSurfaceMapping(proj, cam, {28, 21});
    const auto truth = [&](const Eigen::Vector2d& p) { return *scene.rig->projectorToCamera(p, scene.wall); };
    // The residual is about the noise; the map is closer to the truth than
    // the noisy corners are.
    EXPECT_NEAR(m.rmsCameraPx, 0.15 * std::sqrt(2.0), 0.06);
    EXPECT_LT(denseRms(m.camFromProj, proj, truth), 0.1);
}

TEST(RationalBezier, RejectsBadInput) {
    const std::vector<Eigen::Vector2d> a(10, Eigen::Vector2d::Zero()), b(9, Eigen::Vector2d::Zero());
    EXPECT_THROW(fitRationalBezierAuto(a, b), std::invalid_argument);
    EXPECT_THROW(fitSurfaceMapping(a, a, {5, 3}), std::invalid_argument);
    BezierLayout l;
    l.domain = cv::Rect2d(0, 0, 0, 10);
    EXPECT_THROW(RationalBezierMap{l}, std::invalid_argument);
}

}  // namespace
}  // namespace keystone::vision::surface
