#include <gtest/gtest.h>

#include <Eigen/Core>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <random>
#include <vector>

#include "tests/vision/test_rig.hpp"
#include "vision/homography.hpp"

namespace keystone::vision {
namespace {

TEST(PlaneInducedHomography, MatchesRayPlaneIntersection) {
    const ProCamPair pair = testing::makePair();
    for (const Plane& plane : {testing::tiltedPlane(0, 0, 2.0), testing::tiltedPlane(0.5, -0.3, 1.2),
                               testing::tiltedPlane(-0.6, 0.4, 3.5)}) {
        const Eigen::Matrix3d H = planeInducedHomography(pair, plane);
        EXPECT_NEAR(H(2, 2), 1.0, 1e-12);
        double worst = 0;
        for (double y = -0.5; y <= 479.5; y += 40)
            for (double x = -0.5; x <= 853.5; x += 50) {
                Eigen::Vector3d X;
                ASSERT_TRUE(pair.castProjectorRay({x, y}, plane, &X));
                const Eigen::Vector2d expected = pair.camera.projectUndistorted(X);
                worst = std::max(worst, (applyHomography(H, {x, y}) - expected).norm());
            }
        EXPECT_LT(worst, 1e-8);
    }
}

Eigen::Matrix3d knownH() {
    Eigen::Matrix3d H;
    H << 0.92, -0.11, 31.5, 0.07, 1.08, -12.25, 2.1e-4, -1.3e-4, 1.0;
    return H;
}

TEST(HomographyDLT, RecoversKnownHomographyFromFourPoints) {
    const std::vector<Eigen::Vector2d> src{{-0.5, -0.5}, {853.5, -0.5}, {853.5, 479.5}, {-0.5, 479.5}};
    std::vector<Eigen::Vector2d> dst;
    for (const auto& p : src) dst.push_back(applyHomography(knownH(), p));
    const Eigen::Matrix3d H = homographyDLT(src, dst);
    EXPECT_LT((H - knownH()).cwiseAbs().maxCoeff() / knownH().norm(), 1e-9);
}

TEST(HomographyDLT, RecoversKnownHomographyFromManyPoints) {
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> ux(0, 854), uy(0, 480);
    std::vector<Eigen::Vector2d> src, dst;
    for (int i = 0; i < 200; ++i) {
        src.emplace_back(ux(rng), uy(rng));
        dst.push_back(applyHomography(knownH(), src.back()));
    }
    const Eigen::Matrix3d H = homographyDLT(src, dst);
    EXPECT_LT((H - knownH()).cwiseAbs().maxCoeff() / knownH().norm(), 1e-9);
    for (const auto& p : src) EXPECT_LT((applyHomography(H, p) - applyHomography(knownH(), p)).norm(), 1e-8);
}

TEST(HomographyDLT, AgreesWithFindHomographyOnNoisyPoints) {
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> ux(0, 854), uy(0, 480);
    std::normal_distribution<double> noise(0, 0.5);
    std::vector<Eigen::Vector2d> src, dst;
    std::vector<cv::Point2d> cs, cd;
    for (int i = 0; i < 100; ++i) {
        src.emplace_back(ux(rng), uy(rng));
        dst.push_back(applyHomography(knownH(), src.back()) + Eigen::Vector2d(noise(rng), noise(rng)));
        cs.emplace_back(src.back().x(), src.back().y());
        cd.emplace_back(dst.back().x(), dst.back().y());
    }
    const Eigen::Matrix3d H = homographyDLT(src, dst);
    cv::Mat Hcv = cv::findHomography(cs, cd, 0);  // plain least squares, all points
    Eigen::Matrix3d Hocv;
    cv::cv2eigen(Hcv, Hocv);
    // Both are least-squares fits of the same data: they map the image the
    // same way to a small fraction of the noise, and stay near the truth.
    double worstOcv = 0, worstTruth = 0;
    for (double y = 0; y < 480; y += 40)
        for (double x = 0; x < 854; x += 40) {
            worstOcv = std::max(worstOcv, (applyHomography(H, {x, y}) - applyHomography(Hocv, {x, y})).norm());
            worstTruth = std::max(worstTruth, (applyHomography(H, {x, y}) - applyHomography(knownH(), {x, y})).norm());
        }
    EXPECT_LT(worstOcv, 0.25);
    EXPECT_LT(worstTruth, 0.6);
}

TEST(HomographyDLT, RejectsTooFewPoints) {
    const std::vector<Eigen::Vector2d> three{{0, 0}, {1, 0}, {0, 1}};
    EXPECT_THROW(homographyDLT(three, three), std::invalid_argument);
}

}  // namespace
}  // namespace keystone::vision
