// The renderer against the analytic geometry of vision/.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <numbers>
#include <opencv2/core.hpp>

#include "sim/rig.hpp"
#include "vision/homography.hpp"

namespace keystone::sim {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// The wall seen from the camera: yawed and pitched by the given angles about
// the point `distance` metres ahead on the optical axis.
Pose wallPose(double yawDeg, double pitchDeg, double distance, double rollDeg = 0) {
    Pose p;
    p.R = (Eigen::AngleAxisd(yawDeg * kDeg, Eigen::Vector3d::UnitY()) *
           Eigen::AngleAxisd(pitchDeg * kDeg, Eigen::Vector3d::UnitX()) *
           Eigen::AngleAxisd(rollDeg * kDeg, Eigen::Vector3d::UnitZ()))
              .toRotationMatrix();
    p.t = Eigen::Vector3d(0.05, -0.03, distance);
    return p;
}

std::vector<Pose> testPoses() {
    return {wallPose(0, 0, 1.8), wallPose(25, 0, 1.5, 3), wallPose(-20, 15, 2.3, -2), wallPose(12, -18, 1.2)};
}

Rig plainRig(RigOptics optics = {}) {
    WallLook look;
    look.textureContrast = 0;
    look.pictureFrame = false;
    look.doorEdge = false;
    return Rig(defaultPair(640, 480), makePlaneSurface(), look, optics);
}

TEST(RigGeometry, TruthPlaneFollowsConventions) {
    const Rig rig = plainRig();
    for (const Pose& pose : testPoses()) {
        const vision::Plane plane = rig.truthPlane(pose);
        EXPECT_NEAR(plane.n.norm(), 1.0, 1e-12);
        EXPECT_GT(plane.d, 0);
        // n points away from the camera: the wall's origin and a point 1 m
        // along the wall lie on it; the camera centre is on the d > 0 side.
        EXPECT_NEAR(plane.n.dot(pose.t), plane.d, 1e-12);
        EXPECT_NEAR(plane.n.dot(pose.toCamera({1.0, -0.5, 0.0})), plane.d, 1e-12);
        EXPECT_GT(plane.n.z(), 0);
    }
}

TEST(RigGeometry, HomographyAgreesWithRayCasting) {
    const Rig rig = plainRig();
    const auto& pair = rig.pair();
    for (const Pose& pose : testPoses()) {
        const Eigen::Matrix3d H = vision::planeInducedHomography(pair, rig.truthPlane(pose));
        double worst = 0;
        for (int j = 0; j <= 8; ++j) {
            for (int i = 0; i <= 10; ++i) {
                const Eigen::Vector2d xp(-0.5 + i * pair.projector.width / 10.0, -0.5 + j * pair.projector.height / 8.0);
                const auto cast = rig.projectorToCamera(xp, pose);
                ASSERT_TRUE(cast.has_value());
                const Eigen::Vector2d viaH = pair.camera.distort(vision::applyHomography(H, xp));
                worst = std::max(worst, (*cast - viaH).norm());
            }
        }
        EXPECT_LT(worst, 1e-6);
    }
}

TEST(RigGeometry, ProjectorToCameraMatchesCastProjectorRay) {
    const Rig rig = plainRig();
    const auto& pair = rig.pair();
    const Pose pose = wallPose(25, 10, 1.6);
    for (const Eigen::Vector2d& xp : {Eigen::Vector2d(0, 0), Eigen::Vector2d(853, 479), Eigen::Vector2d(400.25, 101.5)}) {
        Eigen::Vector3d X;
        ASSERT_TRUE(pair.castProjectorRay(xp, rig.truthPlane(pose), &X));
        const auto xc = rig.projectorToCamera(xp, pose);
        ASSERT_TRUE(xc.has_value());
        EXPECT_LT((*xc - pair.camera.project(X)).norm(), 1e-9);
    }
    // A wall behind the projector is missed.
    Pose behind = pose;
    behind.t.z() = -2.0;
    EXPECT_FALSE(rig.projectorToCamera({427, 240}, behind).has_value());
}

TEST(RigGeometry, DefaultPairViewsContainTheProjection) {
    for (const auto& [w, h] : {std::pair{640, 480}, std::pair{320, 240}}) {
        const vision::ProCamPair pair = defaultPair(w, h);
        EXPECT_EQ(pair.camera.width, w);
        EXPECT_EQ(pair.camera.height, h);
        EXPECT_NEAR(pair.camera.K(0, 0), 600.0 * w / 640, 1e-12);
        EXPECT_NEAR((pair.R.transpose() * pair.R - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
        EXPECT_NEAR(pair.R.determinant(), 1, 1e-12);
        EXPECT_NEAR(pair.projectorCentre().x(), 0.06, 0.005);  // 6 cm to the right
        // Angular half-widths: the camera sees wider than the projector casts.
        const double camHalf = std::atan((pair.camera.K(0, 2) + 0.5) / pair.camera.K(0, 0));
        const double projHalf = std::atan((pair.projector.K(0, 2) + 0.5) / pair.projector.K(0, 0));
        EXPECT_GT(camHalf, projHalf + 3 * kDeg);
    }
    // The 320x240 camera is the 640x480 one with pixels twice as large.
    const auto big = defaultPair(640, 480), small = defaultPair(320, 240);
    const Eigen::Vector3d X(0.3, -0.2, 1.7);
    EXPECT_LT((small.camera.project(X) - ((big.camera.project(X).array() + 0.5) / 2 - 0.5).matrix()).norm(), 1e-9);
}

// A field of symmetric Gaussian spots centred on integer projector pixels:
// defocus, bilinear sampling, supersampling and camera blur are all
// point-symmetric about each centre, so the centroid of a spot's image is the
// camera projection of the centre up to second-order perspective terms.
TEST(RigRender, SpotCentroidsLandOnTheAnalyticProjection) {
    RigOptics optics;
    optics.noiseSigma = 0;
    optics.vignetting = 0;
    const Rig rig = plainRig(optics);
    const auto& pair = rig.pair();
    const int pw = pair.projector.width, ph = pair.projector.height;

    const double sigma = 3.0;
    std::vector<Eigen::Vector2d> centres;
    cv::Mat spots(ph, pw, CV_8UC3, cv::Scalar::all(0));
    for (int j = 0; j < 3; ++j) {
        for (int i = 0; i < 5; ++i) {
            const int u = 60 + i * 183, v = 50 + j * 190;
            centres.emplace_back(u, v);
            for (int dv = -12; dv <= 12; ++dv)
                for (int du = -12; du <= 12; ++du) {
                    const double value = 255.0 * std::exp(-(du * du + dv * dv) / (2 * sigma * sigma));
                    spots.at<cv::Vec3b>(v + dv, u + du) = cv::Vec3b::all(cv::saturate_cast<uchar>(value));
                }
        }
    }
    const cv::Mat black(ph, pw, CV_8UC3, cv::Scalar::all(0));

    double worst = 0;
    for (const Pose& pose : testPoses()) {
        cv::Mat lit, dark;
        rig.render(spots, pose, 7).convertTo(lit, CV_32FC3);
        rig.render(black, pose, 7).convertTo(dark, CV_32FC3);
        const cv::Mat diff = lit - dark;
        const vision::Plane plane = rig.truthPlane(pose);
        for (const Eigen::Vector2d& xp : centres) {
            Eigen::Vector3d X;
            ASSERT_TRUE(pair.castProjectorRay(xp, plane, &X));
            const Eigen::Vector2d expected = pair.camera.project(X);
            const int cx = static_cast<int>(std::lround(expected.x())), cy = static_cast<int>(std::lround(expected.y()));
            const int r = 8;
            ASSERT_TRUE(cx - r >= 0 && cy - r >= 0 && cx + r < diff.cols && cy + r < diff.rows);
            double sum = 0, sx = 0, sy = 0;
            for (int y = cy - r; y <= cy + r; ++y)
                for (int x = cx - r; x <= cx + r; ++x) {
                    const cv::Vec3f d = diff.at<cv::Vec3f>(y, x);
                    const double m = d[0] + d[1] + d[2];
                    sum += m;
                    sx += m * x;
                    sy += m * y;
                }
            ASSERT_GT(sum, 1000) << "no spot near " << expected.transpose();
            const Eigen::Vector2d centroid(sx / sum, sy / sum);
            worst = std::max(worst, (centroid - expected).norm());
            EXPECT_LT((centroid - expected).norm(), 0.05)
                << "projector " << xp.transpose() << " expected " << expected.transpose() << " got "
                << centroid.transpose();
        }
    }
    std::printf("worst spot centroid error: %.4f px\n", worst);
}

TEST(RigRender, ProjectorLightsOnlyItsFootprint) {
    RigOptics optics;
    optics.noiseSigma = 0;
    const Rig rig = plainRig(optics);
    const auto& pair = rig.pair();
    const Pose pose = wallPose(20, 5, 1.7);
    const cv::Mat white(pair.projector.height, pair.projector.width, CV_8UC3, cv::Scalar::all(255));
    const cv::Mat black(pair.projector.height, pair.projector.width, CV_8UC3, cv::Scalar::all(0));
    const cv::Mat lit = rig.render(white, pose, 1), dark = rig.render(black, pose, 1);
    ASSERT_EQ(lit.type(), CV_8UC3);
    ASSERT_EQ(lit.size(), cv::Size(640, 480));
    // Inside: the projected centre is bright; ambient-only wall is dark.
    const Eigen::Vector2d centre = *rig.projectorToCamera({426.5, 239.5}, pose);
    const cv::Vec3b in = lit.at<cv::Vec3b>(static_cast<int>(centre.y()), static_cast<int>(centre.x()));
    const cv::Vec3b out = dark.at<cv::Vec3b>(static_cast<int>(centre.y()), static_cast<int>(centre.x()));
    EXPECT_GT(in[1], 200);
    EXPECT_LT(out[1], 90);
    // Outside the footprint (camera corners here), the two renders agree.
    for (const cv::Point p : {cv::Point(2, 2), cv::Point(637, 2), cv::Point(2, 477), cv::Point(637, 477)})
        EXPECT_EQ(lit.at<cv::Vec3b>(p), dark.at<cv::Vec3b>(p)) << p;
    // Expected ambient level for the plain paint: 255 (albedo * ambient)^(1/gamma).
    const WallLook look;
    const double g = 255 * std::pow(look.base[1] * optics.ambient, 1 / optics.gamma);
    EXPECT_NEAR(dark.at<cv::Vec3b>(240, 320)[1], g, 1.0);
}

TEST(RigRender, VignettingDarkensTheCorners) {
    RigOptics optics;
    optics.noiseSigma = 0;
    const Rig rig = plainRig(optics);
    const auto& pair = rig.pair();
    const Pose pose = wallPose(0, 0, 1.7);
    const cv::Mat white(pair.projector.height, pair.projector.width, CV_8UC3, cv::Scalar::all(255));
    const cv::Mat lit = rig.render(white, pose, 1);
    const auto at = [&](double u, double v) {
        const Eigen::Vector2d c = *rig.projectorToCamera({u, v}, pose);
        return lit.at<cv::Vec3b>(static_cast<int>(std::lround(c.y())), static_cast<int>(std::lround(c.x())))[1];
    };
    EXPECT_GT(at(426.5, 239.5), at(20, 20) + 10);
}

TEST(RigRender, SameSeedSameBytesOtherSeedOtherNoise) {
    const Rig rig(defaultPair(640, 480), makePlaneSurface(), WallLook{}, RigOptics{});
    const Rig again(defaultPair(640, 480), makePlaneSurface(), WallLook{}, RigOptics{});
    const cv::Mat image = composeProjectorImage(cv::Mat(90, 160, CV_8UC3, cv::Scalar(30, 200, 90)), 854, 480, 12);
    const Pose pose = wallPose(15, 5, 1.9);
    const cv::Mat a = rig.render(image, pose, 42), b = again.render(image, pose, 42), c = rig.render(image, pose, 43);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0);
    EXPECT_GT(cv::norm(a, c, cv::NORM_L1) / (a.total() * 3), 0.8);  // sigma 2 noise: ~1.6 mean |diff|
}

TEST(RigRender, WallTextureFollowsTheLookSeed) {
    RigOptics optics;
    optics.noiseSigma = 0;
    WallLook one, two;
    one.seed = 1;
    two.seed = 2;
    const Rig a(defaultPair(320, 240), makePlaneSurface(), one, optics);
    const Rig b(defaultPair(320, 240), makePlaneSurface(), two, optics);
    const cv::Mat black(480, 854, CV_8UC3, cv::Scalar::all(0));
    EXPECT_GT(cv::norm(a.render(black, wallPose(0, 0, 2), 1), b.render(black, wallPose(0, 0, 2), 1), cv::NORM_INF), 0);
}

TEST(RigRender, CardInFrontOfTheWall) {
    RigOptics optics;
    optics.noiseSigma = 0;
    WallLook look;
    look.pictureFrame = look.doorEdge = false;
    look.textureContrast = 0;
    look.wallAlbedoScale = 0.2;
    look.cardSize = Eigen::Vector2d(0.4, 0.3);
    look.cardPose.t = Eigen::Vector3d(0, 0, -0.3);  // 30 cm in front of the wall
    look.cardPose.R = Eigen::Matrix3d::Identity();
    const Rig rig(defaultPair(640, 480), makePlaneSurface(), look, optics);
    const Pose pose = wallPose(0, 0, 2.0);
    const cv::Mat black(480, 854, CV_8UC3, cv::Scalar::all(0));
    const cv::Mat frame = rig.render(black, pose, 1);
    // The card's centre: wall point (0, 0, -0.3) in the camera.
    const Eigen::Vector2d c = rig.pair().camera.project(pose.toCamera({0, 0, -0.3}));
    const double cardLevel = 255 * std::pow(look.cardAlbedo * optics.ambient, 1 / optics.gamma);
    EXPECT_NEAR(frame.at<cv::Vec3b>(static_cast<int>(c.y()), static_cast<int>(c.x()))[1], cardLevel, 1.5);
    // Beside the card: the dark wall.
    const Eigen::Vector2d w = rig.pair().camera.project(pose.toCamera({0.6, 0, 0}));
    EXPECT_LT(frame.at<cv::Vec3b>(static_cast<int>(w.y()), static_cast<int>(w.x()))[1], cardLevel * 0.6);
}

TEST(RigRender, RejectsAWrongProjectorImage) {
    const Rig rig = plainRig();
    EXPECT_THROW(rig.render(cv::Mat(480, 640, CV_8UC3), Pose{}, 1), std::invalid_argument);
    EXPECT_THROW(rig.render(cv::Mat(480, 854, CV_8UC1), Pose{}, 1), std::invalid_argument);
}

TEST(RigRender, FrameTime) {
    const Rig rig(defaultPair(640, 480), makePlaneSurface(), WallLook{}, RigOptics{});
    const cv::Mat image = composeProjectorImage(cv::Mat(360, 640, CV_8UC3, cv::Scalar(200, 100, 50)), 854, 480, 12);
    rig.render(image, wallPose(10, 5, 1.8), 1);  // builds the ray table
    const int n = 5;
    // Processor time, not wall time: the figure that matters is one core's
    // work, and it does not swing with the load of a shared build machine.
    const std::clock_t start = std::clock();
    for (int i = 0; i < n; ++i) rig.render(image, wallPose(10 + i, 5, 1.8), static_cast<uint64_t>(i));
    const double ms = 1000.0 * static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC / n;
    RecordProperty("ms_per_frame", std::to_string(ms));
    std::printf("render 640x480, supersample 2: %.1f ms CPU per frame\n", ms);
}

}  // namespace
}  // namespace keystone::sim
