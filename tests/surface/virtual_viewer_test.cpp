// The triangulated on-board mode (vision/surface/virtual_viewer.hpp): the
// board's calibrated camera-projector pair triangulates the checkerboard's
// corners on a concave screen, a virtual viewer stands on the surface's
// axis, and the map fitted for it must put the content where that viewer
// sees an undistorted rectangle: every mapped projector pixel, ray-cast onto
// the true surface and projected into the virtual viewer, within 1 px RMS
// of where its content pixel belongs in target_rect.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>

#include "tests/surface/fit_rig.hpp"
#include "vision/surface/surface_fit.hpp"
#include "vision/surface/virtual_viewer.hpp"

namespace keystone::vision::surface {
namespace {

using testing::Shape;

std::optional<Eigen::Vector3d> truthHit(const testing::ViewerScene& s, const Eigen::Vector2d& xp) {
    const ProCamPair& pair = s.rig->pair();
    const Eigen::Vector3d o = pair.projectorCentre();
    const Eigen::Vector3d d = (pair.R.transpose() * (pair.projector.K.inverse() * Eigen::Vector3d(xp.x(), xp.y(), 1))).normalized();
    const auto hit = s.rig->surface().intersect(s.wall.toWall(o), s.wall.R.transpose() * d);
    if (!hit) return std::nullopt;
    return s.wall.toCamera(*hit);
}

TEST(VirtualViewer, TriangulatedMapIsRightFromTheViewersPosition) {
    const auto scene = testing::makeViewerScene(Shape::Cylinder);
    const ProCamPair& pair = scene.rig->pair();
    const cv::Size projector(pair.projector.width, pair.projector.height), inner(19, 13), content(1280, 720);
    const auto proj = testing::gridCorners(projector, inner);
    const auto cam = testing::truthCamera(scene, proj, 0.1, 7);  // the board camera's detected corners
    std::vector<cv::Point2d> projected, seenByBoard;
    for (size_t k = 0; k < proj.size(); ++k) {
        projected.emplace_back(proj[k].x(), proj[k].y());
        seenByBoard.emplace_back(cam[k].x(), cam[k].y());
    }
    const Triangulation t = triangulateCorners(pair, seenByBoard, projected);
    ASSERT_TRUE(t.error.empty()) << t.error;
    EXPECT_LT(t.rmsGapM, 0.002);
    double worstPoint = 0;
    for (size_t k = 0; k < proj.size(); ++k) worstPoint = std::max(worstPoint, (t.points[k] - *truthHit(scene, proj[k])).norm());
    EXPECT_LT(worstPoint, 0.01) << "triangulated corners off the surface";

    const VirtualViewer viewer = viewerOnAxis(t.points, 2.5, {1024, 768});
    // The concave cylinder's axis is the wall's normal: the viewer stands
    // on it, 2.5 m out, looking straight back.
    EXPECT_GT(viewer.R.row(2).dot(Eigen::Vector3d(0, 0, 1)), 0.99);
    const std::vector<cv::Point2d> seen = viewedCorners(viewer, t.points);
    const SurfaceFit fit = fitSurface({{projector, projected, seen}}, inner, content, {1024, 768});
    ASSERT_TRUE(fit.ok) << fit.reason;
    const Similarity S = Similarity::fill(fit.targetRect, content);
    const WarpMap& w = fit.maps[0];
    double sum = 0, worst = 0;
    int n = 0;
    for (int y = 0; y < projector.height; y += 3)
        for (int x = 0; x < projector.width; x += 3) {
            const float qx = w.mapX.at<float>(y, x), qy = w.mapY.at<float>(y, x);
            if (qx < 0 || qy < 0) continue;
            const auto X = truthHit(scene, Eigen::Vector2d(x, y));
            ASSERT_TRUE(X.has_value());
            const double e = (viewer.project(*X) - S.toCamera(Eigen::Vector2d(qx, qy))).norm();
            sum += e * e;
            worst = std::max(worst, e);
            ++n;
        }
    const double rms = std::sqrt(sum / std::max(n, 1));
    std::printf("triangulated: %d pixels, %.3f px RMS, %.3f px worst from the virtual viewer; rays %.2f mm apart RMS\n", n,
                rms, worst, 1000 * t.rmsGapM);
    EXPECT_GT(n, 5000);
    EXPECT_LT(rms, 1.0);
}

TEST(VirtualViewer, RejectsRaysThatDoNotMeet) {
    const auto scene = testing::makeViewerScene(Shape::Plane);
    const std::vector<cv::Point2d> cam = {{512, 384}}, proj = {{0, 0}, {1, 1}};
    EXPECT_FALSE(triangulateCorners(scene.rig->pair(), cam, proj).error.empty());
    EXPECT_THROW(viewerOnAxis({Eigen::Vector3d(0, 0, 2)}, 2.5, {640, 480}), std::invalid_argument);
}

}  // namespace
}  // namespace keystone::vision::surface
