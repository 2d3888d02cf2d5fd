// The pro-cam calibration procedure (seed 000, Part 1) on the simulated rig:
// a bright card held at several poses in front of a dark wall, the
// projector showing the calibration patterns, the camera with sensor noise.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <random>

#include <opencv2/imgproc.hpp>

#include "sim/rig.hpp"
#include "vision/procam_calibration.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

const Eigen::Vector2d kCardSize(0.45, 0.32);

struct CardPlacement {
    double depth, yawDeg, pitchDeg, x, y;  // card centre in the camera frame (the wall is frontal)
};

const CardPlacement kPlacements[] = {
    {1.0, 0, 0, 0.0, 0.0},        {1.3, 25, 0, -0.15, 0.05}, {1.1, -25, 5, 0.08, 0.0},
    {1.5, 0, 20, 0.10, 0.08},     {1.2, 15, -20, -0.10, -0.06}, {1.7, -10, 10, 0.2, 0.0},
};

// The wall 3 m away, facing the camera, painted dark.
const ks::Pose kWall{Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 3.0)};

ks::Pose cardPoseInWall(const CardPlacement& p) {
    ks::Pose card;
    card.R = (Eigen::AngleAxisd(p.yawDeg * M_PI / 180, Eigen::Vector3d::UnitY()) *
              Eigen::AngleAxisd(p.pitchDeg * M_PI / 180, Eigen::Vector3d::UnitX()))
                 .toRotationMatrix();
    card.t = kWall.toWall(Eigen::Vector3d(p.x, p.y, p.depth));
    return card;
}

ks::Rig rigFor(const kv::ProCamPair& pair, const CardPlacement& p) {
    ks::WallLook look;
    look.cardSize = kCardSize;
    look.cardPose = cardPoseInWall(p);
    look.wallAlbedoScale = 0.15;
    look.pictureFrame = false;
    look.doorEdge = false;
    ks::RigOptics optics;  // default: noise 2 grey levels, blur, defocus, vignetting
    return ks::Rig(pair, ks::makePlaneSurface(), look, optics);
}

// The card in the camera frame for a placement: X_c = R X_card + t.
ks::Pose cardInCamera(const CardPlacement& p) {
    const ks::Pose c = cardPoseInWall(p);
    return {kWall.R * c.R, kWall.R * c.t + kWall.t};
}

struct Captured {
    std::vector<std::vector<cv::Mat>> frames;  // per placement
};

const Captured& captures(const kv::ProCamPair& truth, const kv::CrossGrid& grid) {
    static const Captured cap = [&] {
        Captured c;
        const std::vector<cv::Mat> patterns = kv::calibrationPatterns(grid);
        uint64_t seed = 100;
        for (const auto& p : kPlacements) {
            const ks::Rig rig = rigFor(truth, p);
            std::vector<cv::Mat> frames;
            for (const auto& pattern : patterns) frames.push_back(rig.render(pattern, kWall, seed++));
            c.frames.push_back(std::move(frames));
        }
        return c;
    }();
    return cap;
}

TEST(ProCamCalibration, PatternsAndGrid) {
    const kv::CrossGrid grid;
    const auto patterns = kv::calibrationPatterns(grid);
    ASSERT_EQ(static_cast<int>(patterns.size()), 2 + grid.bits());
    EXPECT_GE(1 << grid.bits(), grid.count());
    EXPECT_LT(1 << (grid.bits() - 1), grid.count());
    // Cross 5's centre pixel is lit in the all-crosses frame and in the bit
    // frames of its set bits only.
    const Eigen::Vector2d c = grid.centre(5);
    const cv::Point at(static_cast<int>(c.x()), static_cast<int>(c.y()));
    EXPECT_EQ(patterns[1].at<cv::Vec3b>(at)[0], 255);
    EXPECT_EQ(patterns[2].at<cv::Vec3b>(at)[0], 255);  // bit 0 of 5
    EXPECT_EQ(patterns[3].at<cv::Vec3b>(at)[0], 0);    // bit 1
    EXPECT_EQ(patterns[4].at<cv::Vec3b>(at)[0], 255);  // bit 2
    // Symmetric strokes: the lit pixels' centroid is the centre.
    cv::Mat grey;
    cv::extractChannel(patterns[1], grey, 0);
    const cv::Rect box(at.x - grid.armPx - 2, at.y - grid.armPx - 2, 2 * grid.armPx + 5, 2 * grid.armPx + 5);
    const cv::Moments m = cv::moments(grey(box), true);
    EXPECT_NEAR(box.x + m.m10 / m.m00, c.x(), 1e-9);
    EXPECT_NEAR(box.y + m.m01 / m.m00, c.y(), 1e-9);
}

TEST(ProCamCalibration, DetectsCardAndCrossesAccurately) {
    const kv::ProCamPair truth = ks::defaultPair();
    const kv::CrossGrid grid;
    const Captured& cap = captures(truth, grid);
    double worstCorner = 0, sumCross = 0, worstCross = 0, worstTilt = 0;
    int crosses = 0;
    for (size_t k = 0; k < std::size(kPlacements); ++k) {
        const auto& frames = cap.frames[k];
        const auto corners = kv::detectCardCorners(frames[0], truth.camera);
        ASSERT_TRUE(corners) << "placement " << k;
        const ks::Pose card = cardInCamera(kPlacements[k]);
        const double w = kCardSize.x() / 2, h = kCardSize.y() / 2;
        const Eigen::Vector3d local[4] = {{-w, -h, 0}, {w, -h, 0}, {w, h, 0}, {-w, h, 0}};
        for (size_t i = 0; i < 4; ++i)
            worstCorner = std::max(worstCorner, ((*corners)[i] - truth.camera.project(card.toCamera(local[i]))).norm());

        const auto pose = kv::estimateCardPose(truth.camera, *corners, kCardSize);
        ASSERT_TRUE(pose);
        // A card facing the camera has a weakly determined tilt (0.15 px on
        // the corners moves it by 3 degrees): the bound is loose on purpose.
        const double tilt = std::acos(std::min(1.0, pose->plane.n.dot(card.R.col(2))));
        worstTilt = std::max(worstTilt, tilt);
        EXPECT_LT(tilt, 0.07) << "placement " << k;
        EXPECT_LT((pose->t - card.t).norm(), 0.01) << "placement " << k;

        kv::Plane cardPlane;
        cardPlane.n = card.R.col(2);
        cardPlane.d = cardPlane.n.dot(card.t);
        const auto seen = kv::detectCrosses(frames, *corners, grid);
        EXPECT_GE(seen.size(), 10u) << "placement " << k;
        for (const auto& c : seen) {
            Eigen::Vector3d X;
            ASSERT_TRUE(truth.castProjectorRay(grid.centre(c.index), cardPlane, &X));
            const double e = (truth.camera.project(X) - c.camera).norm();
            EXPECT_LT(e, 1.0) << "placement " << k << " cross " << c.index;  // right identity, sub-pixel
            sumCross += e;
            worstCross = std::max(worstCross, e);
            ++crosses;
        }
    }
    std::printf("card corners: worst %.3f px; card tilt error: worst %.2f deg; crosses: %d, mean %.3f px, "
                "worst %.3f px\n",
                worstCorner, worstTilt * 180 / M_PI, crosses, sumCross / crosses, worstCross);
    EXPECT_LT(worstCorner, 0.5);
    EXPECT_LT(sumCross / crosses, 0.3);
}

TEST(ProCamCalibration, RecoversThePairToUnderAPixel) {
    const kv::ProCamPair truth = ks::defaultPair();
    const kv::CrossGrid grid;
    const auto result = kv::calibrateProCam(truth.camera, grid, captures(truth, grid).frames, kCardSize);
    ASSERT_TRUE(result);
    EXPECT_EQ(result->poses, static_cast<int>(std::size(kPlacements)));

    // Back-projection of held-out points: random projector pixels at random
    // depths (0.8 .. 3 m) in front of the projector, through the recovered G
    // versus where they really are.
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> ux(0, 853), uy(0, 479), depth(0.8, 3.0);
    const Eigen::Matrix<double, 3, 4> G = result->pair.G();
    double sum = 0, worst = 0;
    const int n = 2000;
    for (int i = 0; i < n; ++i) {
        const Eigen::Vector2d xp(ux(rng), uy(rng));
        const Eigen::Vector3d dirP = truth.projector.K.inverse() * xp.homogeneous();
        const Eigen::Vector3d X = truth.R.transpose() * (depth(rng) * dirP - truth.t);
        const Eigen::Vector3d q = G * X.homogeneous();
        const double e = (q.head<2>() / q.z() - xp).norm();
        sum += e;
        worst = std::max(worst, e);
    }
    const kv::ProCamPair& p = result->pair;
    std::printf("calibration: %d points from %d poses, fit RMS %.3f px; back-projection error mean %.3f px, "
                "worst %.3f px; fx %.1f (true %.1f), cy %.1f (true %.1f), baseline %.4f m (true %.4f)\n",
                result->points, result->poses, result->reprojectionRmsPx, sum / n, worst, p.projector.K(0, 0),
                truth.projector.K(0, 0), p.projector.K(1, 2), truth.projector.K(1, 2), p.projectorCentre().norm(),
                truth.projectorCentre().norm());
    EXPECT_LT(sum / n, 1.0);
    EXPECT_LT(worst, 2.0);
    EXPECT_LT(result->reprojectionRmsPx, 1.0);
    EXPECT_NEAR(p.projector.K(0, 0), truth.projector.K(0, 0), 0.03 * truth.projector.K(0, 0));
    EXPECT_LT((p.projectorCentre() - truth.projectorCentre()).norm(), 0.02);
    EXPECT_EQ(p.camera.K, truth.camera.K);
}

TEST(ProCamCalibration, OnePoseIsNotEnough) {
    const kv::ProCamPair truth = ks::defaultPair();
    const kv::CrossGrid grid;
    const auto& all = captures(truth, grid).frames;
    // One card pose: every point on one plane, G undetermined.
    EXPECT_FALSE(kv::calibrateProCam(truth.camera, grid, {all[0]}, kCardSize));
    // No card at all in a black frame.
    const cv::Mat black(truth.camera.height, truth.camera.width, CV_8UC3, cv::Scalar::all(0));
    EXPECT_FALSE(kv::detectCardCorners(black, truth.camera));
}

}  // namespace
