// The effects of time, projector and room on rendered frames, each shown
// present against what its parameters predict; and the named effects and
// geometry knobs as scenarios take them. Small cameras, a frame or two each.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <complex>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "sim/effects.hpp"
#include "sim/scenario.hpp"
#include "vision/calibration.hpp"

namespace keystone::sim {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

std::string readText(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

ScenarioOptions small(const std::string& effects = "", int frames = 3) {
    ScenarioOptions o;
    o.cameraWidth = 320;
    o.cameraHeight = 240;
    o.frames = frames;
    o.noiseSigma = 0;
    o.effects = effects;
    return o;
}

// A still wall in front of a rig that yaws at `rateDegPerS` (the wall's pose
// rotates about the camera's vertical axis).
void panAt(Scenario& scene, double rateDegPerS) {
    const Pose base = scene.wallPoses[0];
    scene.trajectory = [base, rateDegPerS](double t) {
        const Eigen::Matrix3d Rt = Eigen::AngleAxisd(-rateDegPerS * kDeg * t, Eigen::Vector3d::UnitY()).toRotationMatrix();
        Pose p;
        p.R = Rt * base.R;
        p.t = Rt * base.t;
        return p;
    };
    for (int i = 0; i < scene.frameCount(); ++i) scene.wallPoses[static_cast<size_t>(i)] = scene.trajectory(scene.frameTime(i));
}

Shot shotOf(const Scenario& scene, int i) {
    Shot shot;
    shot.time = scene.frameTime(i);
    shot.pose = scene.wallPoses[static_cast<size_t>(i)];
    shot.poseAt = [&scene](double t) { return scene.poseAt(t); };
    return shot;
}

cv::Mat projectorImage(const Scenario& scene) {
    const auto& p = scene.rig.pair().projector;
    return composeProjectorImage(scene.content, p.width, p.height, scene.greenFramePx);
}

// The door's edge (wall x = 0.78 m, paint to the dark casing) in row y of a
// linear frame lit by the room alone: where the light falls through half
// way, searched within +-8 px of column `guess`.
double doorEdge(const cv::Mat& linear, int y, double guess) {
    const int x0 = static_cast<int>(guess) - 8, x1 = static_cast<int>(guess) + 8;
    std::vector<double> v;
    for (int x = x0; x <= x1; ++x) {
        const cv::Vec3f p = linear.at<cv::Vec3f>(y, x);
        v.push_back(p[0] + p[1] + p[2]);
    }
    const double half = 0.5 * (v.front() + *std::min_element(v.begin(), v.end()));
    for (size_t i = 1; i < v.size(); ++i)
        if (v[i] <= half && v[i - 1] > half) return x0 + static_cast<double>(i - 1) + (v[i - 1] - half) / (v[i - 1] - v[i]);
    return NAN;
}

// Camera x velocity (px/s) of the wall point seen at camera pixel px at time t.
double imageVelocityX(const Scenario& scene, const Eigen::Vector2d& px, double t) {
    const Pose now = scene.poseAt(t);
    const vision::Plane plane = scene.rig.truthPlane(now);
    const Eigen::Vector3d ray = scene.rig.pair().camera.ray(px);
    const Eigen::Vector3d Xw = now.toWall(ray * (plane.d / plane.n.dot(ray)));
    const double dt = 1e-3;
    const auto& cam = scene.rig.pair().camera;
    return (cam.project(scene.poseAt(t + dt).toCamera(Xw)).x() - cam.project(scene.poseAt(t - dt).toCamera(Xw)).x()) / (2 * dt);
}

// The room alone: the projector shows black.
cv::Mat blackImage(const Scenario& scene) {
    const auto& p = scene.rig.pair().projector;
    return cv::Mat(p.height, p.width, CV_8UC3, cv::Scalar::all(0));
}

TEST(TimeEffects, RollingShutterSlantsAMovingEdgeAsTheReadoutPredicts) {
    Scenario scene = makeScenario("still", small());
    panAt(scene, 40);
    RigOptics optics = scene.rig.optics();
    optics.blurSigmaPx = 0;
    const Rig global = scene.rig.withOptics(optics);
    optics.readoutMs = 30;
    const Rig rolling = scene.rig.withOptics(optics);
    const cv::Mat gs = global.renderLinear(blackImage(scene), shotOf(scene, 1));
    const cv::Mat rs = rolling.renderLinear(blackImage(scene), shotOf(scene, 1));
    const Eigen::Vector2d door = scene.rig.pair().camera.project(scene.wallPoses[1].toCamera({0.78, 0.0, 0.0}));
    ASSERT_GT(door.x(), 20);
    ASSERT_LT(door.x(), 300);
    const int yTop = 40, yBottom = 200;
    const double gsTop = doorEdge(gs, yTop, door.x()), gsBottom = doorEdge(gs, yBottom, door.x());
    const double rsTop = doorEdge(rs, yTop, gsTop), rsBottom = doorEdge(rs, yBottom, gsBottom);
    ASSERT_TRUE(std::isfinite(gsTop + gsBottom + rsTop + rsBottom));
    // Row y is seen (y - 119.5) * 30 ms / 239 after the middle row.
    const double v = imageVelocityX(scene, door, scene.frameTime(1));
    const double predicted = v * (yBottom - yTop) * 30e-3 / (240 - 1);
    ASSERT_GT(std::abs(predicted), 2.0);
    EXPECT_NEAR((rsBottom - rsTop) - (gsBottom - gsTop), predicted, 0.1 * std::abs(predicted));
    // The middle row is the frame's time: there the two agree.
    EXPECT_NEAR(doorEdge(rs, 120, door.x()), doorEdge(gs, 120, door.x()), 0.05);
}

TEST(TimeEffects, MotionBlurSpreadsAMovingEdgeOverTheExposure) {
    Scenario scene = makeScenario("still", small());
    panAt(scene, 40);
    RigOptics optics = scene.rig.optics();
    optics.blurSigmaPx = 0;
    const Rig sharp = scene.rig.withOptics(optics);
    optics.exposureMs = 25;
    const Rig blurred = scene.rig.withOptics(optics);
    const Eigen::Vector2d door = scene.rig.pair().camera.project(scene.wallPoses[1].toCamera({0.78, 0.0, 0.0}));
    // Width of the door edge's fall (90% to 10% of the step) in row 120.
    const auto fallWidth = [&](const cv::Mat& linear) {
        std::vector<double> v;
        for (int x = static_cast<int>(door.x()) - 10; x <= static_cast<int>(door.x()) + 6; ++x) {
            const cv::Vec3f p = linear.at<cv::Vec3f>(120, x);
            v.push_back(p[0] + p[1] + p[2]);
        }
        const double hi = v.front(), lo = *std::min_element(v.begin(), v.end());
        int a = -1, b = -1;
        for (size_t i = 0; i < v.size(); ++i) {
            if (a < 0 && v[i] < lo + 0.9 * (hi - lo)) a = static_cast<int>(i);
            if (b < 0 && v[i] < lo + 0.1 * (hi - lo)) b = static_cast<int>(i);
        }
        return b - a;
    };
    const double travel = std::abs(imageVelocityX(scene, door, scene.frameTime(1))) * 25e-3;  // px during the exposure
    ASSERT_GT(travel, 4.0);
    EXPECT_LE(fallWidth(sharp.renderLinear(blackImage(scene), shotOf(scene, 1))), 2);
    const int blurredWidth = fallWidth(blurred.renderLinear(blackImage(scene), shotOf(scene, 1)));
    EXPECT_GE(blurredWidth, 0.7 * travel);
    EXPECT_LE(blurredWidth, travel + 2);
}

TEST(TimeEffects, DroppedFramesAndJitteredTimestamps) {
    Scenario scene = makeScenario("hold", small("drop=0.2,jitter=3", 300));
    int drops = 0;
    double jitter2 = 0;
    for (int i = 0; i < scene.frameCount(); ++i) {
        if (i > 0) drops += static_cast<int>(std::lround((scene.frameTime(i) - scene.frameTime(i - 1)) * scene.frameRate)) - 1;
        const double d = scene.timestamp(i) - scene.frameTime(i);
        jitter2 += d * d;
        // The truth follows the capture time.
        EXPECT_LT((scene.wallPoses[static_cast<size_t>(i)].t - scene.trajectory(scene.frameTime(i)).t).norm(), 1e-12);
    }
    const double lost = static_cast<double>(drops) / (drops + scene.frameCount());
    EXPECT_NEAR(lost, 0.2, 0.05);
    EXPECT_NEAR(std::sqrt(jitter2 / scene.frameCount()) * 1e3, 3.0, 0.5);
}

// Mean green excess per row over the middle columns.
std::vector<double> rowGreen(const cv::Mat& linear) {
    std::vector<double> out;
    for (int y = 0; y < linear.rows; ++y) {
        double s = 0;
        for (int x = 100; x < 220; ++x) s += linear.at<cv::Vec3f>(y, x)[1];
        out.push_back(s / 120);
    }
    return out;
}

TEST(ProjectorEffects, DlpShortExposureShowsBandsWithThePredictedPeriod) {
    const Scenario ideal = makeScenario("still", small());
    const auto& p = ideal.rig.pair().projector;
    const cv::Mat green(p.height, p.width, CV_8UC3, cv::Scalar(0, 255, 0));
    const std::vector<double> base = rowGreen(ideal.rig.renderLinear(green, shotOf(ideal, 0)));
    // The band signal: each row's green over what it is without the sequence,
    // on the rows the projection covers.
    const auto bands = [&](const std::string& effects) {
        const Scenario s = makeScenario("still", small(effects));
        const std::vector<double> rows = rowGreen(s.rig.renderLinear(green, shotOf(s, 0)));
        const double top = *std::max_element(base.begin(), base.end());
        std::vector<double> out;
        for (size_t y = 0; y < rows.size(); ++y)
            if (base[y] > 0.6 * top) out.push_back(rows[y] / base[y]);
        return out;
    };
    const std::vector<double> rows = bands("dlp=120,dlp_drift=0,exposure=4,readout=28");
    ASSERT_GT(rows.size(), 120u);
    // Rows per colour cycle: the cycle over the readout's time per row.
    const double predicted = (1.0 / 120) / (28e-3 / 239);
    double best = 0, bestPeriod = 0;
    const double mean = std::accumulate(rows.begin(), rows.end(), 0.0) / static_cast<double>(rows.size());
    for (double period = 30; period <= 150; period += 0.25) {
        std::complex<double> s = 0;
        for (size_t y = 0; y < rows.size(); ++y)
            s += (rows[y] - mean) * std::polar(1.0, -2 * std::numbers::pi * static_cast<double>(y) / period);
        if (std::abs(s) > best) best = std::abs(s), bestPeriod = period;
    }
    EXPECT_NEAR(bestPeriod, predicted, 0.05 * predicted);
    const auto [lo, hi] = std::minmax_element(rows.begin(), rows.end());
    EXPECT_LT(*lo, 0.25 * *hi);  // green is missing from some rows
    EXPECT_NEAR(mean, 1.0, 0.2);  // and brighter in others: the average light is kept

    // An exposure of two whole cycles sees every field once: no bands.
    for (const double r : bands("dlp=120,dlp_drift=0,exposure=16.6667,readout=28")) EXPECT_NEAR(r, 1.0, 0.01);
}

TEST(ProjectorEffects, DlpBandsDriftFromFrameToFrame) {
    Scenario scene = makeScenario("still", small("dlp=120,exposure=4,readout=28"));
    const auto& p = scene.rig.pair().projector;
    const cv::Mat green(p.height, p.width, CV_8UC3, cv::Scalar(0, 255, 0));
    const auto a = rowGreen(scene.rig.renderLinear(green, shotOf(scene, 0)));
    const auto b = rowGreen(scene.rig.renderLinear(green, shotOf(scene, 2)));
    double diff = 0;
    for (size_t y = 0; y < a.size(); ++y) diff += std::abs(a[y] - b[y]);
    EXPECT_GT(diff / static_cast<double>(a.size()), 0.01);
}

TEST(ProjectorEffects, BlackLevelAndImpureGreen) {
    const Scenario ideal = makeScenario("still", small());
    const Scenario real = makeScenario("still", small("contrast=50,green_leak=0.2"));
    const auto& p = ideal.rig.pair().projector;
    const cv::Mat black(p.height, p.width, CV_8UC3, cv::Scalar::all(0));
    const cv::Mat green(p.height, p.width, CV_8UC3, cv::Scalar(0, 255, 0));
    const cv::Vec3f centreIdeal = ideal.rig.renderLinear(black, shotOf(ideal, 0)).at<cv::Vec3f>(120, 160);
    const cv::Vec3f centreReal = real.rig.renderLinear(black, shotOf(real, 0)).at<cv::Vec3f>(120, 160);
    // Black shows 1/50 of the projector's white on top of the ambient.
    EXPECT_GT(centreReal[1] - centreIdeal[1], 0.01);
    const cv::Vec3f g = real.rig.renderLinear(green, shotOf(real, 0)).at<cv::Vec3f>(120, 160);
    const cv::Vec3f gIdeal = ideal.rig.renderLinear(green, shotOf(ideal, 0)).at<cv::Vec3f>(120, 160);
    EXPECT_GT(g[2] - centreReal[2], 0.1 * (gIdeal[1] - centreIdeal[1]));  // the green field lights red too
}

TEST(RoomEffects, BrickAndWallpaperAreStrongTextures) {
    const auto contrast = [](const std::string& effects) {
        const Scenario made = makeScenario("still", small(effects + (effects.empty() ? "" : ",") + "ambient=1"));
        WallLook look = made.rig.look();
        look.pictureFrame = look.doorEdge = false;  // the wall alone
        const Rig rig = made.rig.withLook(look);
        cv::Mat grey;
        cv::cvtColor(rig.render(blackImage(made), made.wallPoses[0], 1)(cv::Rect(100, 60, 120, 120)), grey, cv::COLOR_BGR2GRAY);
        cv::Scalar m, sd;
        cv::meanStdDev(grey, m, sd);
        return sd[0] / m[0];
    };
    const double plain = contrast("");
    EXPECT_GT(contrast("wall=brick"), 4 * plain);
    EXPECT_GT(contrast("wall=wallpaper"), 4 * plain);
}

TEST(RoomEffects, GreenPosterOnTheWall) {
    ScenarioOptions o = small("poster");
    const Scenario s = makeScenario("still", o);
    const auto& pair = s.rig.pair();
    const cv::Mat black(pair.projector.height, pair.projector.width, CV_8UC3, cv::Scalar::all(0));
    const Eigen::Vector4d r = s.rig.look().posterRect;
    const Eigen::Vector2d px = pair.camera.project(s.wallPoses[0].toCamera({0.5 * (r[0] + r[2]), 0.5 * (r[1] + r[3]), 0}));
    ASSERT_TRUE(px.x() > 0 && px.x() < 320 && px.y() > 0 && px.y() < 240);
    const cv::Vec3b c = s.rig.render(black, s.wallPoses[0], 1).at<cv::Vec3b>(static_cast<int>(px.y()), static_cast<int>(px.x()));
    EXPECT_GT(c[1], 1.5 * c[0]);
    EXPECT_GT(c[1], 1.5 * c[2]);
    const Scenario none = makeScenario("still", small());
    const cv::Vec3b w = none.rig.render(black, none.wallPoses[0], 1).at<cv::Vec3b>(static_cast<int>(px.y()), static_cast<int>(px.x()));
    EXPECT_LT(w[1], 1.2 * w[2]);
}

TEST(RoomEffects, GreenContentReachesTheFramesInnerEdge) {
    const Scenario s = makeScenario("still", small("green_content"));
    const cv::Mat img = projectorImage(s);
    // Next to the frame on the left, right and bottom sides: green content
    // (the composer's bilinear warp leaves the content's outermost pixel
    // ring unwritten on the right and bottom, one projector pixel).
    const int g = s.greenFramePx;
    const cv::Vec3b left = img.at<cv::Vec3b>(240, g), right = img.at<cv::Vec3b>(240, 852 - g),
                    bottom = img.at<cv::Vec3b>(478 - g, 427);
    EXPECT_GT(left[1], 200);
    EXPECT_LT(left[0] + left[2], 60);
    EXPECT_GT(right[1], 200);
    EXPECT_GT(bottom[1], 150);
    EXPECT_EQ(s.content.cols, 854 - 2 * g);  // the content fills the inside of the frame
}

TEST(RoomEffects, HandCrossesThePictureAndCastsAShadow) {
    Scenario s = makeScenario("hold", small("hand", 60));
    const Scenario none = makeScenario("hold", small("", 60));
    // Out of view at the start, across the picture later.
    EXPECT_EQ(cv::norm(s.renderFrame(0), none.renderFrame(0), cv::NORM_INF), 0);
    cv::Mat diff;
    cv::absdiff(s.renderFrame(40), none.renderFrame(40), diff);
    cv::cvtColor(diff, diff, cv::COLOR_BGR2GRAY);
    EXPECT_GT(cv::countNonZero(diff > 10), 320 * 240 / 100);
}

TEST(RoomEffects, FrameOverTheWallsEdge) {
    const Scenario s = makeScenario("hold", small("wall_edge=0.3"));
    const Scenario none = makeScenario("hold", small());
    cv::Mat diff;
    cv::absdiff(s.renderFrame(0), none.renderFrame(0), diff);
    cv::cvtColor(diff, diff, cv::COLOR_BGR2GRAY);
    // Everything right of the edge changes (surface, light); the left does not.
    EXPECT_GT(cv::countNonZero(diff > 10), 320 * 240 / 10);
    EXPECT_EQ(cv::countNonZero(diff(cv::Rect(0, 0, 60, 240)) > 0), 0);
}

TEST(RoomEffects, DaylightBrighterThanTheProjector) {
    const Scenario s = makeScenario("still", small("ambient=2"));
    EXPECT_NEAR(s.rig.optics().ambient, 2 * s.rig.optics().projectorGain, 1e-12);
    // The exposure is set for the room: the wall outside the picture is
    // brighter, the projected green's contrast against it lower.
    const Scenario dim = makeScenario("still", small());
    const auto& pp = s.rig.pair().projector;
    const cv::Mat green(pp.height, pp.width, CV_8UC3, cv::Scalar(0, 255, 0));
    const cv::Mat black(pp.height, pp.width, CV_8UC3, cv::Scalar::all(0));
    const auto excess = [&](const Scenario& sc) {
        const cv::Vec3b g = sc.rig.render(green, sc.wallPoses[0], 1).at<cv::Vec3b>(120, 160);
        const cv::Vec3b b = sc.rig.render(black, sc.wallPoses[0], 1).at<cv::Vec3b>(120, 160);
        return std::pair<double, double>(g[1] - b[1], b[1]);
    };
    const auto [brightExcess, brightWall] = excess(s);
    const auto [dimExcess, dimWall] = excess(dim);
    EXPECT_GT(brightWall, dimWall + 60);
    EXPECT_LT(brightExcess, 0.6 * dimExcess);
    // A sensor saturates only where the light exceeds full scale for the
    // exposure set: the room's light does not clip the projected green (a
    // clipped band is flat-topped and its halfway crossing moves).
    for (const char* ambient : {"ambient=1", "ambient=2", "ambient=4"}) {
        const Scenario room = makeScenario("still", small(ambient));
        const cv::Mat lit = room.rig.render(green, room.wallPoses[0], 1);
        double peak = 0;
        cv::minMaxLoc(lit.reshape(1), nullptr, &peak);
        EXPECT_LT(peak, 250) << ambient;
        EXPECT_GT(excess(room).first, 20) << ambient;
    }
}

TEST(GeometryKnobs, PairAndCalibrationFollowTheKnobs) {
    const Scenario s = makeScenario("hold", small("size=640x360,fov=90,k1=-0.3,k2=0.08,offset=0,baseline=0.15,frame_px=2", 1));
    const auto& pair = s.rig.pair();
    EXPECT_EQ(pair.camera.width, 640);
    EXPECT_NEAR(pair.camera.K(0, 0), 320.0, 1e-9);  // (W / 2) / tan(45 deg)
    EXPECT_EQ(pair.camera.distortion.k1, -0.3);
    EXPECT_EQ(pair.camera.distortion.k2, 0.08);
    EXPECT_NEAR(pair.projector.K(1, 2), 239.5, 1e-9);
    EXPECT_NEAR(pair.projectorCentre().norm(), 0.15, 0.005);
    EXPECT_EQ(s.greenFramePx, 6);  // 2 camera px at 320 / 1000 px per radian
    // The calibration written matches the rig, distortion included.
    const std::string dir = ::testing::TempDir() + "/geometry_knobs_scene";
    writeScene(s, dir);
    const vision::ProCamPair read = vision::parseCalibration(readText(dir + "/calibration.yml"), dir);
    EXPECT_EQ(read.camera.distortion.k1, -0.3);
    EXPECT_LT((read.camera.K - pair.camera.K).norm(), 1e-9);
    EXPECT_LT((read.projector.K - pair.projector.K).norm(), 1e-9);
    EXPECT_LT((read.t - pair.t).norm(), 1e-12);
    std::filesystem::remove_all(dir);
}

TEST(GeometryKnobs, DistanceAndAnglesMoveTheTrajectory) {
    const Scenario s = makeScenario("hold", small("distance=3.5,yaw=40,pitch=25", 1));
    const vision::Plane plane = s.truthPlane(0);
    // The rig drifts and trembles by a few degrees around the knobs' values.
    EXPECT_NEAR(plane.d, 3.5, 0.05);
    EXPECT_NEAR(std::acos(plane.n.z()) / kDeg, std::acos(std::cos(40 * kDeg) * std::cos(25 * kDeg)) / kDeg, 4);
}

TEST(GeometryKnobs, TurnedCameraLosesASideOfTheFrame) {
    const Scenario s = makeScenario("hold", small("turn=-14", 1));
    const auto& p = s.rig.pair().projector;
    const auto right = s.rig.projectorToCamera({p.width - 0.5, 0.5 * p.height}, s.wallPoses[0]);
    const auto left = s.rig.projectorToCamera({-0.5, 0.5 * p.height}, s.wallPoses[0]);
    ASSERT_TRUE(left && right);
    EXPECT_GT(left->x(), 0);
    EXPECT_GT(right->x(), 320);  // off the camera's view
}

TEST(Effects, NamesPresetsAndErrors) {
    const EffectList l = parseEffects("webcam, jpeg=50");
    EXPECT_EQ(l.effects.back().first, "jpeg");
    EXPECT_GT(l.effects.size(), 5u);
    EXPECT_THROW(parseEffects("jpg=70"), std::invalid_argument);
    EXPECT_THROW(makeScenario("still", small("jpeg=170", 1)), std::invalid_argument);
    EXPECT_THROW(parseEffects("distance"), std::invalid_argument);
    Scenario s = makeScenario("still", small("webcam"));
    EXPECT_EQ(s.rig.optics().sensor.jpegQuality, 70);
    EXPECT_TRUE(s.rig.optics().sensor.bayer);
    EXPECT_THROW(applyEffects(s, "fov=60"), std::invalid_argument);
    applyEffects(s, "readout=20");
    EXPECT_EQ(s.rig.optics().readoutMs, 20);
    // Every effect is off by default: a scenario without effects renders as before.
    const Scenario plain = makeScenario("still", small());
    EXPECT_FALSE(plain.rig.optics().sensor.active());
    EXPECT_FALSE(plain.rig.optics().dlp.enabled);
    EXPECT_EQ(plain.rig.optics().exposureMs, 0);
}

}  // namespace
}  // namespace keystone::sim
