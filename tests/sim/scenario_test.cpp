// The named scenarios: geometry of every trajectory, determinism, and the
// parts that compose the projector image.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <opencv2/core.hpp>
#include <set>

#include "sim/scenario.hpp"
#include "vision/homography.hpp"

namespace keystone::sim {
namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;

ScenarioOptions fullLength(int w, int h) {
    ScenarioOptions o;
    o.cameraWidth = w;
    o.cameraHeight = h;
    o.frames = 0;
    return o;
}

TEST(Scenario, NamesAreKnownAndUnknownNamesThrow) {
    const auto names = scenarioNames();
    EXPECT_EQ(std::set<std::string>(names.begin(), names.end()),
              (std::set<std::string>{"still", "sweep", "distance", "tremor", "pan", "handheld", "cylinder",
                                     "heightfield", "hold"}));
    EXPECT_THROW(makeScenario("nope", {}), std::invalid_argument);
    ScenarioOptions bad;
    bad.frames = -1;
    EXPECT_THROW(makeScenario("still", bad), std::invalid_argument);
}

TEST(Scenario, OptionsAreHonoured) {
    ScenarioOptions o;
    o.frames = 17;
    o.noiseSigma = 0.5;
    o.cameraWidth = 320;
    o.cameraHeight = 240;
    const Scenario s = makeScenario("sweep", o);
    EXPECT_EQ(s.name, "sweep");
    EXPECT_EQ(s.frameCount(), 17);
    EXPECT_DOUBLE_EQ(s.rig.optics().noiseSigma, 0.5);
    EXPECT_EQ(s.rig.pair().camera.width, 320);
    EXPECT_DOUBLE_EQ(s.frameRate, 30.0);
    EXPECT_EQ(s.greenFramePx, 12);
    EXPECT_EQ(s.content.size(), cv::Size(640, 360));
    EXPECT_EQ(s.content.type(), CV_8UC3);
    EXPECT_GT(makeScenario("sweep", fullLength(640, 480)).frameCount(), 60);  // 0: own length
    EXPECT_TRUE(makeScenario("still", {}).rig.surface().isPlanar());
    EXPECT_FALSE(makeScenario("cylinder", {}).rig.surface().isPlanar());
    EXPECT_FALSE(makeScenario("heightfield", {}).rig.surface().isPlanar());
}

// The contract the pipeline tests rely on: the whole projected picture is in
// view, with a margin, in every frame of every scenario.
TEST(Scenario, ProjectorCornersStayInsideTheCameraImage) {
    for (const auto& [w, h] : {std::pair{640, 480}, std::pair{320, 240}}) {
        for (const auto& name : scenarioNames()) {
            const Scenario s = makeScenario(name, fullLength(w, h));
            const auto& proj = s.rig.pair().projector;
            const double pw = proj.width, ph = proj.height;
            double margin = 1e9;
            for (int i = 0; i < s.frameCount(); ++i) {
                for (const Eigen::Vector2d& xp : {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(pw - 0.5, -0.5),
                                                  Eigen::Vector2d(pw - 0.5, ph - 0.5), Eigen::Vector2d(-0.5, ph - 0.5),
                                                  Eigen::Vector2d(pw / 2, -0.5), Eigen::Vector2d(pw / 2, ph - 0.5)}) {
                    const auto xc = s.rig.projectorToCamera(xp, s.wallPoses[static_cast<size_t>(i)]);
                    ASSERT_TRUE(xc.has_value()) << name << " frame " << i;
                    margin = std::min({margin, xc->x() + 0.5, xc->y() + 0.5, w - 0.5 - xc->x(), h - 0.5 - xc->y()});
                }
            }
            EXPECT_GE(margin, 20.0) << name << " at " << w << "x" << h;
        }
    }
}

TEST(Scenario, WallPosesAreThoseOfAHandHeldProjector) {
    for (const auto& name : scenarioNames()) {
        const Scenario s = makeScenario(name, fullLength(640, 480));
        double maxTilt = 0, minD = 1e9, maxD = 0, maxRate = 0;
        for (int i = 0; i < s.frameCount(); ++i) {
            const Pose& p = s.wallPoses[static_cast<size_t>(i)];
            EXPECT_NEAR((p.R.transpose() * p.R - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
            const vision::Plane plane = s.truthPlane(i);
            EXPECT_GT(plane.d, 0);
            maxTilt = std::max(maxTilt, std::acos(plane.n.z()) * kRadToDeg);
            minD = std::min(minD, plane.d);
            maxD = std::max(maxD, plane.d);
            if (i > 0) {
                const Eigen::AngleAxisd step(p.R * s.wallPoses[static_cast<size_t>(i) - 1].R.transpose());
                maxRate = std::max(maxRate, std::abs(step.angle()) * kRadToDeg * s.frameRate);
            }
        }
        EXPECT_LE(maxTilt, 36.0) << name;
        EXPECT_GE(minD, 1.0) << name;
        EXPECT_LE(maxD, 2.6) << name;
        EXPECT_LE(maxRate, 70.0) << name;  // pans peak at ~60 deg/s plus tremor
        if (name == "pan") {
            EXPECT_GE(maxRate, 45.0);
        }
        if (name == "still") {
            // Not exactly zero where the compiler fuses multiply-adds
            // (aarch64): the same pose composed twice differs in the last bit.
            EXPECT_LT(maxRate, 1e-9);
        }
        if (name == "sweep" || name == "handheld") {
            EXPECT_GE(maxTilt, 20.0) << name;
        }
        if (name == "distance") {
            EXPECT_LE(minD, 1.3);
            EXPECT_GE(maxD, 2.3);
        }
    }
}

// Tremor is an 8-12 Hz oscillation: in "tremor" the frame-to-frame rotation
// keeps changing direction, a few tenths of a degree at a time.
TEST(Scenario, TremorShakesAtAFewTenthsOfADegree) {
    const Scenario s = makeScenario("tremor", fullLength(640, 480));
    int reversals = 0;
    double prev = 0, maxStep = 0;
    for (int i = 1; i < s.frameCount(); ++i) {
        const Eigen::AngleAxisd step(s.wallPoses[static_cast<size_t>(i)].R *
                                     s.wallPoses[static_cast<size_t>(i) - 1].R.transpose());
        const double yawStep = (step.angle() * step.axis()).y();
        if (i > 1 && (yawStep > 0) != (prev > 0)) ++reversals;
        prev = yawStep;
        maxStep = std::max(maxStep, std::abs(step.angle()) * kRadToDeg);
    }
    EXPECT_GT(reversals, s.frameCount() / 4);
    EXPECT_GT(maxStep, 0.15);
    EXPECT_LT(maxStep, 1.5);
}

TEST(Scenario, SeedSelectsTheSession) {
    const Scenario a = makeScenario("handheld", {}), b = makeScenario("handheld", {});
    ScenarioOptions other;
    other.seed = 2;
    const Scenario c = makeScenario("handheld", other);
    ASSERT_EQ(a.frameCount(), b.frameCount());
    for (int i = 0; i < a.frameCount(); ++i) {
        EXPECT_EQ(a.wallPoses[static_cast<size_t>(i)].R, b.wallPoses[static_cast<size_t>(i)].R);
        EXPECT_EQ(a.wallPoses[static_cast<size_t>(i)].t, b.wallPoses[static_cast<size_t>(i)].t);
    }
    EXPECT_GT((a.wallPoses[30].R - c.wallPoses[30].R).norm(), 1e-4);
}

TEST(Scenario, FramesAreByteIdenticalForTheSameSeed) {
    ScenarioOptions o;
    o.frames = 3;
    const Scenario a = makeScenario("handheld", o), b = makeScenario("handheld", o);
    o.seed = 9;
    const Scenario c = makeScenario("handheld", o);
    for (int i = 0; i < 3; ++i) {
        const cv::Mat fa = a.renderFrame(i), fb = b.renderFrame(i);
        EXPECT_EQ(cv::norm(fa, fb, cv::NORM_INF), 0) << "frame " << i;
        EXPECT_GT(cv::norm(fa, c.renderFrame(i), cv::NORM_L1), 0) << "frame " << i;
    }
    // Frame noise does not depend on render order, and differs frame to frame.
    EXPECT_EQ(cv::norm(a.renderFrame(2), b.renderFrame(2), cv::NORM_INF), 0);
    EXPECT_THROW(a.renderFrame(3), std::out_of_range);
}

TEST(Scenario, NonPlanarWallsAreRendered) {
    ScenarioOptions o;
    o.frames = 1;
    o.cameraWidth = 320;
    o.cameraHeight = 240;
    for (const char* name : {"cylinder", "heightfield"}) {
        const Scenario s = makeScenario(name, o);
        const cv::Mat f = s.renderFrame(0);
        ASSERT_EQ(f.size(), cv::Size(320, 240));
        // The projected centre is lit (bright) wherever the surface bends.
        const auto c = s.rig.projectorToCamera({426.5, 300}, s.wallPoses[0]);
        ASSERT_TRUE(c.has_value());
        EXPECT_GT(cv::mean(f(cv::Rect(static_cast<int>(c->x()) - 3, static_cast<int>(c->y()) - 3, 7, 7)))[1], 100);
    }
}

TEST(Surfaces, IntersectionsLieOnTheSurface) {
    const auto cylinder = makeCylinderSurface(2.0);
    const auto field = makeHeightFieldSurface(0.03, 0.9, 0.7);
    const Eigen::Vector3d origin(0.1, -0.05, -1.9);
    for (int j = -4; j <= 4; ++j) {
        for (int i = -5; i <= 5; ++i) {
            const Eigen::Vector3d dir = Eigen::Vector3d(0.1 * i, 0.08 * j, 1.0).normalized();
            const auto c = cylinder->intersect(origin, dir);
            ASSERT_TRUE(c.has_value());
            EXPECT_NEAR(c->x() * c->x() + (c->z() + 2.0) * (c->z() + 2.0), 4.0, 1e-9);
            EXPECT_GE(c->z(), -2.0);
            EXPECT_LE(c->z(), 1e-12);  // bends towards the viewer
            EXPECT_NEAR(((*c - origin).normalized() - dir).norm(), 0, 1e-9);
            const auto f = field->intersect(origin, dir);
            ASSERT_TRUE(f.has_value());
            const double h = 0.03 * std::sin(2 * std::numbers::pi * f->x() / 0.9) *
                             std::sin(2 * std::numbers::pi * f->y() / 0.7);
            EXPECT_NEAR(f->z(), h, 1e-9);
            EXPECT_NEAR(((*f - origin).normalized() - dir).norm(), 0, 1e-9);
        }
    }
    EXPECT_NEAR(cylinder->intersect({0, 0, -1}, {0, 0, 1})->z(), 0.0, 1e-12);  // through the wall origin
    EXPECT_FALSE(makePlaneSurface()->intersect({0, 0, -1}, {0, 0, -1}).has_value());
    EXPECT_THROW(makeCylinderSurface(0), std::invalid_argument);
}

TEST(ProjectorImage, GreenFrameAroundFittedContent) {
    cv::Mat content(360, 640, CV_8UC3, cv::Scalar(10, 20, 250));
    const cv::Mat img = composeProjectorImage(content, 854, 480, 12);
    ASSERT_EQ(img.size(), cv::Size(854, 480));
    ASSERT_EQ(img.type(), CV_8UC3);
    for (const cv::Point p : {cv::Point(0, 0), cv::Point(853, 479), cv::Point(11, 240), cv::Point(427, 11),
                              cv::Point(842, 100), cv::Point(300, 468)})
        EXPECT_EQ(img.at<cv::Vec3b>(p), cv::Vec3b(0, 255, 0)) << p;
    EXPECT_EQ(img.at<cv::Vec3b>(240, 427), cv::Vec3b(10, 20, 250));
    // Aspect-preserving fit of 16:9 into 830x456: 810.7 x 456, centred, so a
    // black gap of ~9.7 px on the left and right inside the frame.
    EXPECT_EQ(img.at<cv::Vec3b>(240, 14), cv::Vec3b(0, 0, 0));
    EXPECT_EQ(img.at<cv::Vec3b>(240, 24), cv::Vec3b(10, 20, 250));
    EXPECT_EQ(img.at<cv::Vec3b>(13, 427), cv::Vec3b(10, 20, 250));

    // An explicit pre-warp: content moved by (100, 50) at scale 0.5.
    Eigen::Matrix3d H;
    H << 0.5, 0, 100, 0, 0.5, 50, 0, 0, 1;
    const cv::Mat warped = composeProjectorImage(content, 854, 480, 12, H);
    EXPECT_EQ(warped.at<cv::Vec3b>(60, 110), cv::Vec3b(10, 20, 250));
    EXPECT_EQ(warped.at<cv::Vec3b>(40, 110), cv::Vec3b(0, 0, 0));
    EXPECT_EQ(warped.at<cv::Vec3b>(300, 500), cv::Vec3b(0, 0, 0));
    EXPECT_EQ(warped.at<cv::Vec3b>(5, 5), cv::Vec3b(0, 255, 0));
    EXPECT_THROW(composeProjectorImage(cv::Mat(), 854, 480, 12), std::invalid_argument);
}

}  // namespace
}  // namespace keystone::sim
