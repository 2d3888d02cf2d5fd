#include <gtest/gtest.h>

#include <Eigen/Core>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <random>

#include "tests/vision/test_rig.hpp"
#include "vision/camera.hpp"

namespace keystone::vision {
namespace {

using testing::makePair;

cv::Mat distCoeffs(const Distortion& k) { return (cv::Mat_<double>(1, 5) << k.k1, k.k2, k.p1, k.p2, k.k3); }

TEST(CameraModel, ProjectMatchesOpenCV) {
    const CameraModel cam = makePair().camera;
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> xy(-0.5, 0.5), z(1.0, 3.0);
    std::vector<cv::Point3d> pts;
    for (int i = 0; i < 500; ++i) {
        const double zz = z(rng);
        pts.emplace_back(xy(rng) * zz, xy(rng) * zz * 0.75, zz);
    }
    cv::Mat K;
    cv::eigen2cv(cam.K, K);
    std::vector<cv::Point2d> out;
    cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, distCoeffs(cam.distortion), out);
    double worst = 0;
    for (size_t i = 0; i < pts.size(); ++i) {
        const Eigen::Vector2d p = cam.project({pts[i].x, pts[i].y, pts[i].z});
        worst = std::max(worst, (p - Eigen::Vector2d(out[i].x, out[i].y)).norm());
    }
    EXPECT_LT(worst, 1e-9);
}

TEST(CameraModel, UndistortMatchesOpenCVOverTheImage) {
    const CameraModel cam = makePair().camera;
    cv::Mat K;
    cv::eigen2cv(cam.K, K);
    std::vector<cv::Point2d> in;
    for (double y = -0.5; y <= cam.height - 0.5; y += 23.9)
        for (double x = -0.5; x <= cam.width - 0.5; x += 31.7) in.emplace_back(x, y);
    std::vector<cv::Point2d> out;
    // Many iterations and a tight epsilon: OpenCV's default of 5 iterations
    // is not converged in the corners.
    cv::undistortPoints(in, out, K, distCoeffs(cam.distortion), cv::noArray(), K,
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-15));
    double worst = 0;
    for (size_t i = 0; i < in.size(); ++i) {
        const Eigen::Vector2d u = cam.undistort({in[i].x, in[i].y});
        worst = std::max(worst, (u - Eigen::Vector2d(out[i].x, out[i].y)).norm());
    }
    EXPECT_LT(worst, 1e-6);
}

TEST(CameraModel, DistortUndistortRoundTrip) {
    const CameraModel cam = makePair().camera;
    double worst = 0;
    for (double y = -0.5; y <= cam.height - 0.5; y += 12.1)
        for (double x = -0.5; x <= cam.width - 0.5; x += 12.3) {
            const Eigen::Vector2d d(x, y);
            worst = std::max(worst, (cam.distort(cam.undistort(d)) - d).norm());
        }
    EXPECT_LT(worst, 1e-8);
}

TEST(CameraModel, RayAndProjectRoundTrip) {
    const CameraModel cam = makePair().camera;
    double worst = 0;
    for (double y = 0; y < cam.height; y += 37)
        for (double x = 0; x < cam.width; x += 41) {
            const Eigen::Vector3d r = cam.ray({x, y});
            EXPECT_NEAR(r.norm(), 1.0, 1e-12);
            EXPECT_GT(r.z(), 0);
            worst = std::max(worst, (cam.project(2.7 * r) - Eigen::Vector2d(x, y)).norm());
            const Eigen::Vector3d ru = cam.rayUndistorted({x, y});
            worst = std::max(worst, (cam.projectUndistorted(1.3 * ru) - Eigen::Vector2d(x, y)).norm());
        }
    EXPECT_LT(worst, 1e-8);
}

TEST(ProCamPair, ProjectorRayAndProjectRoundTrip) {
    const ProCamPair pair = makePair();
    const Plane plane = testing::tiltedPlane(0.3, -0.2, 1.8);
    for (double y = -0.5; y <= 479.5; y += 60)
        for (double x = -0.5; x <= 853.5; x += 80) {
            Eigen::Vector3d X;
            ASSERT_TRUE(pair.castProjectorRay({x, y}, plane, &X));
            EXPECT_NEAR(plane.n.dot(X), plane.d, 1e-12);
            EXPECT_LT((pair.projectToProjector(X) - Eigen::Vector2d(x, y)).norm(), 1e-9);
            const Eigen::Vector3d q = pair.G() * X.homogeneous();
            EXPECT_LT((q.head<2>() / q.z() - Eigen::Vector2d(x, y)).norm(), 1e-9);
        }
    // The projector centre maps to the origin of the projector frame.
    EXPECT_LT((pair.R * pair.projectorCentre() + pair.t).norm(), 1e-15);
}

TEST(ProCamPair, ProjectorRayMissesPlaneBehind) {
    const ProCamPair pair = makePair();
    Plane behind;
    behind.n = Eigen::Vector3d(0, 0, -1);  // n . X = 1: the plane z = -1
    behind.d = 1;
    Eigen::Vector3d X;
    EXPECT_FALSE(pair.castProjectorRay({427, 240}, behind, &X));
}

}  // namespace
}  // namespace keystone::vision
