// The rational Bezier fit against truth mappings: a homography (which the
// rational family holds exactly), a concave cylinder and a curtain seen by a
// viewer camera (ray casting on the simulated rig).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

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

// The denominator of a fit over the whole grid, taken over a part of it
// (the weights there, exact), and control points fitted to that part alone:
// a homography's, which is a rational map of degree 1, still holds where
// the part has no points.
TEST(RationalBezier, ADenominatorCarriedToASubDomainExtrapolatesAHomography) {
    Eigen::Matrix3d H;
    H << 0.9, 0.12, 40, -0.05, 1.1, 25, 6e-4, -4e-4, 1;
    const auto truth = [&](const Eigen::Vector2d& p) { return (H * p.homogeneous()).hnormalized().eval(); };
    const auto proj = testing::gridCorners({854, 480}, {12, 8});
    std::vector<Eigen::Vector2d> cam, innerProj, innerCam;
    for (const auto& p : proj) cam.push_back(truth(p));
    const BezierFit full = fitRationalBezierAuto(proj, cam);
    ASSERT_LT(full.rmsPx, 1e-3);
    Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
    for (int r = 1; r < 7; ++r)
        for (int c = 1; c < 11; ++c) {
            const Eigen::Vector2d p = proj[static_cast<size_t>(r * 12 + c)];
            innerProj.push_back(p);
            innerCam.push_back(cam[static_cast<size_t>(r * 12 + c)]);
            lo = lo.cwiseMin(p);
            hi = hi.cwiseMax(p);
        }
    BezierLayout layout;
    layout.domain = cv::Rect2d(lo.x() - 0.5, lo.y() - 0.5, hi.x() - lo.x() + 1, hi.y() - lo.y() + 1);
    const BezierFit inner = fitRationalBezierWithDenominator(innerProj, innerCam, layout, full.map);
    double worst = 0;
    for (int r = 0; r < 8; ++r)
        for (int c = 0; c < 12; ++c) {
            if (r != 0 && r != 7 && c != 0 && c != 11) continue;
            const Eigen::Vector2d p = proj[static_cast<size_t>(r * 12 + c)];
            worst = std::max(worst, (inner.map(p) - truth(p)).norm());
        }
    EXPECT_LT(inner.rmsPx, 1e-3);
    EXPECT_LT(worst, 1e-2) << "the outer ring, one square beyond the part's points";
    // Unit weights (a polynomial) cannot follow this perspective as far.
    const RationalBezierMap flat(layout);
    const BezierFit polynomial = fitRationalBezierWithDenominator(innerProj, innerCam, layout, flat);
    double polynomialWorst = 0;
    for (const auto& p : proj) polynomialWorst = std::max(polynomialWorst, (polynomial.map(p) - truth(p)).norm());
    std::printf("homography from a sub-domain: ring %.2g px worst with the carried denominator, %.3g px with unit "
                "weights\n",
                worst, polynomialWorst);
    EXPECT_GT(polynomialWorst, 10 * worst);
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
