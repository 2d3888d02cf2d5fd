// The named sessions. A hand-held projector moves the whole rig, camera and
// projector together, so the motion is the rig's pose in front of a fixed
// wall: a position C (wall frame, metres, the viewer at negative z) and a
// heading yaw / pitch / roll. The wall's pose in the camera frame follows:
// with X_w = R_wc X_c + C, the camera sees X_c = R_wc^T (X_w - C).
//
// Angles: yaw turns the rig right (towards +x), pitch tilts it up (towards
// -y), roll about the optical axis; R_wc = Ry(yaw) Rx(pitch) Rz(roll). The
// wall is seen off-axis by acos(cos yaw cos pitch): the trajectories keep
// that under ~35 degrees.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <utility>

#include "sim/card_session.hpp"
#include "sim/effects.hpp"
#include "sim/random.hpp"
#include "sim/scenario.hpp"
#include "vision/planar/calibration_drift.hpp"

namespace keystone::sim {

namespace {

using detail::Random;

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

struct RigState {
    Eigen::Vector3d C{0, 0, -2};        // rig position, wall frame
    double yaw = 0, pitch = 0, roll = 0;  // degrees
};

Pose wallPoseFor(const RigState& s) {
    const Eigen::Matrix3d R_wc = (Eigen::AngleAxisd(s.yaw * kDeg, Eigen::Vector3d::UnitY()) *
                                  Eigen::AngleAxisd(s.pitch * kDeg, Eigen::Vector3d::UnitX()) *
                                  Eigen::AngleAxisd(s.roll * kDeg, Eigen::Vector3d::UnitZ()))
                                     .toRotationMatrix();
    Pose p;
    p.R = R_wc.transpose();
    p.t = -R_wc.transpose() * s.C;
    return p;
}

// 0 -> 1 with zero velocity at both ends (raised cosine); its peak rate is
// pi / 2 per unit time, so a pan of A degrees over T seconds peaks at
// A pi / (2 T) deg/s.
double smoothStep(double u) {
    if (u <= 0) return 0;
    if (u >= 1) return 1;
    return 0.5 - 0.5 * std::cos(kPi * u);
}

// A repeating schedule of holds and pans: {duration, target} segments; a
// segment with the same target as the last is a hold.
double panSchedule(double t, const std::vector<std::pair<double, double>>& segments, double start) {
    double period = 0;
    for (const auto& s : segments) period += s.first;
    double u = std::fmod(t, period);
    double from = start;
    for (const auto& [duration, target] : segments) {
        if (u < duration) return from + (target - from) * smoothStep(u / duration);
        u -= duration;
        from = target;
    }
    return from;
}

// Physiological tremor: two sinusoids in the 8-12 Hz band with slowly
// breathing amplitude, peaking near `amplitude` degrees.
struct Tremor {
    double f1, f2, p1, p2, p3;
    double amplitude;

    Tremor(Random& r, double amp)
        : f1(r.uniform(8.0, 10.0)), f2(r.uniform(10.0, 12.0)), p1(r.uniform(0, 2 * kPi)), p2(r.uniform(0, 2 * kPi)),
          p3(r.uniform(0, 2 * kPi)), amplitude(amp) {}

    double at(double t) const {
        const double envelope = 0.75 + 0.25 * std::sin(2 * kPi * t / 1.7 + p3);
        return amplitude / 1.6 * envelope * (std::sin(2 * kPi * f1 * t + p1) + 0.6 * std::sin(2 * kPi * f2 * t + p2));
    }
};

struct Motion {
    std::string name;
    int defaultFrames;
    std::function<RigState(double)> at;
    // The trajectory's mean distance and angles, which the geometry knobs
    // distance / yaw / pitch move.
    double distance = 2.0, yaw = 0, pitch = 0;
};

// Trajectory of a named scenario; phases and tremor frequencies come from the
// seed so two seeds give two different, equally plausible sessions.
Motion motionFor(const std::string& name, uint64_t seed) {
    Random r(seed ^ 0x5eed0f7a11ULL);
    const double ph1 = r.uniform(0, 2 * kPi), ph2 = r.uniform(0, 2 * kPi), ph3 = r.uniform(0, 2 * kPi);
    const double ph4 = r.uniform(0, 2 * kPi);
    const Tremor tremorYaw(r, 0.35), tremorPitch(r, 0.3), tremorRoll(r, 0.2);
    const auto shake = [=](RigState s, double t, double scale) {
        s.yaw += scale * tremorYaw.at(t);
        s.pitch += scale * tremorPitch.at(t);
        s.roll += scale * tremorRoll.at(t);
        return s;
    };

    if (name == "still")
        return {name, 90, [](double) {
                    RigState s;
                    s.C = Eigen::Vector3d(-0.15, 0.05, -1.9);
                    s.yaw = 18;
                    s.pitch = 7;
                    s.roll = 1.5;
                    return s;
                }, 1.9, 18, 7};
    if (name == "sweep")
        return {name, 240, [=](double t) {
                    RigState s;
                    s.C = Eigen::Vector3d(0.05 * std::sin(2 * kPi * t / 11 + ph3), 0.0, -1.9);
                    s.yaw = 26 * std::sin(2 * kPi * t / 8 + ph1);
                    s.pitch = 3 + 12 * std::sin(2 * kPi * t / 5.5 + ph2);
                    s.roll = 2 * std::sin(2 * kPi * t / 7 + ph3);
                    return s;
                }, 1.9, 0, 3};
    if (name == "distance")
        return {name, 180, [=](double t) {
                    RigState s;
                    s.C = Eigen::Vector3d(0.1 + 0.05 * std::sin(2 * kPi * t / 5 + ph2), -0.02, -(1.85 + 0.65 * std::sin(2 * kPi * t / 6 + ph1)));
                    s.yaw = 14 + 4 * std::sin(2 * kPi * t / 7 + ph3);
                    s.pitch = 5 + 3 * std::sin(2 * kPi * t / 4.5 + ph4);
                    s.roll = 1;
                    return s;
                }, 1.85, 14, 5};
    if (name == "tremor")
        return {name, 150, [=](double t) {
                    RigState s;
                    s.C = Eigen::Vector3d(0.05, -0.03, -1.7);
                    s.yaw = 10 + 3 * std::sin(2 * kPi * t / 9 + ph1);
                    s.pitch = 4 + 2 * std::sin(2 * kPi * t / 7 + ph2);
                    s.roll = -1;
                    return shake(s, t, 1.0);
                }, 1.7, 10, 4};
    if (name == "pan")
        return {name, 190, [=](double t) {
                    // Holds and pans of 20-46 degrees, each peaking at <= 60 deg/s.
                    static const std::vector<std::pair<double, double>> kPans = {
                        {0.6, -22}, {0.9, 12}, {0.8, 12}, {0.6, -8}, {0.5, -8}, {0.85, 24}, {0.7, 24}, {1.3, -22}};
                    RigState s;
                    s.C = Eigen::Vector3d(0.0, 0.0, -2.0);
                    s.yaw = panSchedule(t, kPans, -22);
                    s.pitch = 4 + 6 * std::sin(2 * kPi * t / 4.1 + ph1);
                    return shake(s, t, 0.6);
                }, 2.0, 0, 4};
    if (name == "handheld")
        return {name, 300, [=](double t) {
                    // A slow sweep, distance changes, brief pans of +-12 degrees
                    // (<= 45 deg/s on top of the sweep's ~10) and tremor.
                    static const std::vector<std::pair<double, double>> kPans = {
                        {1.2, 0}, {0.45, 12}, {1.5, 12}, {0.45, 0}, {1.0, 0}, {0.45, -12}, {1.2, -12}, {0.45, 0}};
                    RigState s;
                    s.C = Eigen::Vector3d(0.05 * std::sin(2 * kPi * t / 6.5 + ph4), 0.03 * std::sin(2 * kPi * t / 5.1 + ph3),
                           -(1.85 + 0.5 * std::sin(2 * kPi * t / 7.7 + ph3)));
                    s.yaw = 5 + 15 * std::sin(2 * kPi * t / 9 + ph1) + panSchedule(t, kPans, 0);
                    s.pitch = 3 + 10 * std::sin(2 * kPi * t / 6.3 + ph2);
                    s.roll = 2 * std::sin(2 * kPi * t / 8.3 + ph4);
                    return shake(s, t, 1.0);
                }, 1.85, 5, 3};
    // The calibration sessions: on a table 3 m from the wall, facing it;
    // the card or board moves, for as long as its session lasts.
    const auto onATable = [&](double seconds) -> Motion {
        return {name, static_cast<int>(std::lround(seconds * 30)), [](double) {
                    RigState s;
                    s.C = Eigen::Vector3d(0, 0, -3.0);
                    return s;
                }, 3.0, 0, 0};
    };
    if (name == "card") return onATable(defaultCardSession().seconds());
    if (name == "graycode") return onATable(printedBoardSession().seconds());
    if (name == "board") return onATable(defaultBoardSession().seconds());
    if (name == "cylinder" || name == "heightfield")
        return {name, 180, [=](double t) {
                    RigState s;
                    s.C = Eigen::Vector3d(0.0, 0.0, -1.9);
                    s.yaw = 12 * std::sin(2 * kPi * t / 8 + ph1);
                    s.pitch = 3 + 6 * std::sin(2 * kPi * t / 6 + ph2);
                    return shake(s, t, 0.5);
                }, 1.9, 0, 3};
    if (name == "screen")
        return {name, 60, [](double) {
                    // On a table 2.2 m in front of a curved screen, a little
                    // to its left and turned towards its middle.
                    RigState s;
                    s.C = Eigen::Vector3d(-0.12, 0.0, -2.2);
                    s.yaw = 4;
                    s.pitch = 2;
                    return s;
                }, 2.2, 4, 2};
    if (name == "hold")
        return {name, 60, [=](double t) {
                    // Held towards the wall: a slow drift of a few degrees
                    // and centimetres, and tremor.
                    RigState s;
                    s.C = Eigen::Vector3d(0.03 * std::sin(2 * kPi * t / 5.3 + ph3), 0.02 * std::sin(2 * kPi * t / 4.3 + ph4), -2.0);
                    s.yaw = 15 + 2 * std::sin(2 * kPi * t / 6 + ph1);
                    s.pitch = 5 + 1.5 * std::sin(2 * kPi * t / 4.7 + ph2);
                    s.roll = 0.5 * std::sin(2 * kPi * t / 7.1 + ph3);
                    return shake(s, t, 1.0);
                }, 2.0, 15, 5};
    throw std::invalid_argument("unknown scenario '" + name + "'");
}

// A colourful 16:9 test card: colour bars, a grey ramp, a grid and a circle.
cv::Mat testContent() {
    const int w = 640, h = 360;
    cv::Mat img(h, w, CV_8UC3, cv::Scalar(40, 40, 40));
    const cv::Scalar bars[] = {{235, 235, 235}, {16, 235, 235}, {235, 235, 16}, {16, 235, 16},
                               {235, 16, 235},  {16, 16, 235},  {235, 16, 16}};
    const int barH = 230;
    for (int i = 0; i < 7; ++i)
        cv::rectangle(img, cv::Rect(i * w / 7, 0, (i + 1) * w / 7 - i * w / 7, barH), bars[i], cv::FILLED);
    for (int i = 0; i < 8; ++i) {
        const int v = 16 + i * 219 / 7;
        cv::rectangle(img, cv::Rect(i * w / 8, barH, (i + 1) * w / 8 - i * w / 8, 70), cv::Scalar(v, v, v), cv::FILLED);
    }
    cv::rectangle(img, cv::Rect(0, barH + 70, w, h - barH - 70), cv::Scalar(120, 60, 20), cv::FILLED);
    for (int x = 40; x < w; x += 40) cv::line(img, {x, 0}, {x, h - 1}, cv::Scalar(90, 90, 90), 1);
    for (int y = 40; y < h; y += 40) cv::line(img, {0, y}, {w - 1, y}, cv::Scalar(90, 90, 90), 1);
    cv::circle(img, {w / 2, h / 2}, 150, cv::Scalar(255, 255, 255), 2, cv::LINE_AA);
    cv::line(img, {w / 2 - 20, h / 2}, {w / 2 + 20, h / 2}, cv::Scalar(0, 0, 0), 3);
    cv::line(img, {w / 2, h / 2 - 20}, {w / 2, h / 2 + 20}, cv::Scalar(0, 0, 0), 3);
    cv::putText(img, "keystoned", {w / 2 - 120, h - 18}, cv::FONT_HERSHEY_SIMPLEX, 1.4, cv::Scalar(255, 255, 255), 3,
                cv::LINE_AA);
    return img;
}

}  // namespace

std::vector<std::string> scenarioNames() {
    return {"still", "sweep", "distance", "tremor", "pan", "handheld", "cylinder", "heightfield", "hold"};
}

std::vector<std::string> calibrationScenarioNames() { return {"card", "graycode", "board", "screen"}; }

Scenario makeScenario(const std::string& name, const ScenarioOptions& options) {
    if (options.frames < 0) throw std::invalid_argument("scenario frames must be >= 0");
    if (!(options.noiseSigma >= 0)) throw std::invalid_argument("scenario noise sigma must be >= 0");
    const Motion motion = motionFor(name, options.seed);
    const EffectList effects = parseEffects(options.effects);
    const Geometry& g = effects.geometry;

    std::shared_ptr<const Surface> surface;
    if (name == "cylinder")
        surface = makeCylinderSurface(2.0);
    else if (name == "heightfield")
        surface = makeHeightFieldSurface(0.03, 0.9, 0.7);
    else if (name == "screen")
        surface = makeCylinderSurface(1.6);
    else
        surface = makePlaneSurface();

    WallLook look;
    look.seed = options.seed;
    RigOptics optics;
    optics.noiseSigma = options.noiseSigma;

    vision::ProCamPair pair = g.changesPair() ? makePair(options.cameraWidth, options.cameraHeight, g)
                                              : defaultPair(options.cameraWidth, options.cameraHeight);
    int greenFramePx = 12;
    if (g.greenFramePx) greenFramePx = *g.greenFramePx;
    if (g.frameCameraPx)  // at equal depth a projector pixel spans fx_cam / fx_proj camera pixels
        greenFramePx = std::max(1, static_cast<int>(std::lround(*g.frameCameraPx * pair.projector.K(0, 0) / pair.camera.K(0, 0))));

    // The trajectory, moved to the knobs' distance and angles; a turned
    // camera sees the wall rotated the other way.
    const double scale = g.distanceM ? *g.distanceM / motion.distance : 1.0;
    const double dYaw = g.yawDeg ? *g.yawDeg - motion.yaw : 0.0, dPitch = g.pitchDeg ? *g.pitchDeg - motion.pitch : 0.0;
    const Eigen::Matrix3d Rc = Eigen::AngleAxisd(-g.cameraTurnDeg.value_or(0.0) * kDeg, Eigen::Vector3d::UnitY()).toRotationMatrix();
    const auto at = motion.at;
    std::function<Pose(double)> trajectory = [at, scale, dYaw, dPitch, Rc](double t) {
        RigState s = at(t);
        s.C *= scale;
        s.yaw += dYaw;
        s.pitch += dPitch;
        Pose p = wallPoseFor(s);
        p.R = Rc * p.R;
        p.t = Rc * p.t;
        return p;
    };

    const double frameRate = 30.0;
    const int frames = options.frames > 0 ? options.frames : motion.defaultFrames;
    std::vector<Pose> poses;
    poses.reserve(static_cast<size_t>(frames));
    for (int i = 0; i < frames; ++i) poses.push_back(trajectory(i / frameRate));

    if (name == "card") {
        // The projector-camera calibration session (sim/card_session.hpp):
        // a white card held in front of a dark wall, in the light of a
        // short exposure that blurs it while it is carried.
        const CardSession session = defaultCardSession();
        look.cardSize = session.cardSize;
        look.cardMotion = cardMotion(session, pair, options.seed);
        look.wallAlbedoScale = 0.15;
        look.pictureFrame = false;
        look.doorEdge = false;
        optics.exposureMs = 8;
        optics.timeSamples = 4;
    }
    if (name == "graycode") {
        // The Gray code session (sim/card_session.hpp): the card
        // session's, with a printed checkerboard held longer at each pose.
        const CardSession session = printedBoardSession();
        look.cardSize = session.cardSize;
        look.cardChecker = {kPrintedBoardCols + 1, kPrintedBoardRows + 1};
        look.cardSquare = kPrintedBoardSquare;
        look.cardMotion = cardMotion(session, pair, options.seed);
        look.wallAlbedoScale = 0.15;
        look.pictureFrame = false;
        look.doorEdge = false;
        optics.exposureMs = 8;
        optics.timeSamples = 4;
    }
    if (name == "board") {
        // The camera calibration session (sim/card_session.hpp): a printed
        // checkerboard held in front of the camera in a lit room (the
        // projector dark), blurred while it is carried.
        const BoardSession session = defaultBoardSession();
        look.cardSize = session.paperSize();
        look.cardChecker = session.squares();
        look.cardSquare = session.squareMetres;
        look.cardMotion = boardMotion(session, pair.camera, options.seed);
        look.wallAlbedoScale = 0.5;
        look.pictureFrame = false;
        look.doorEdge = false;
        optics.ambient = 0.5;
        optics.exposureMs = 10;
        optics.timeSamples = 4;
    }
    if (name == "screen") {
        // A projection screen: plain, no picture frame or door on it.
        look.pictureFrame = false;
        look.doorEdge = false;
    }
    // A knocked camera: the rig renders with the turned pair, the board's
    // file keeps the calibrated one.
    std::optional<vision::ProCamPair> calibration;
    if (g.knocked()) {
        calibration = pair;
        pair = vision::turnCamera(pair, g.knockDeg * kDeg, g.knockMm * 1e-3);
    }
    Scenario scene{name, Rig(std::move(pair), std::move(surface), look, optics), std::move(poses), frameRate,
                   greenFramePx, testContent(), options.seed, {}, {}, {}, {}, std::move(calibration)};
    scene.trajectory = std::move(trajectory);
    applyEffects(scene, effects.effects);
    scene.effects = options.effects;
    return scene;
}

void setCaptureTiming(Scenario& scene, double dropFraction, double jitterMs, uint64_t seed) {
    if (!scene.trajectory) throw std::invalid_argument("setCaptureTiming needs the scenario's trajectory");
    if (!(dropFraction >= 0 && dropFraction < 1) || !(jitterMs >= 0))
        throw std::invalid_argument("setCaptureTiming: drop fraction must be 0..1, jitter >= 0");
    Random r(seed ^ 0xd20bf7a3eULL);
    const int n = scene.frameCount();
    scene.frameTimes.clear();
    scene.timestamps.clear();
    long tick = 0;
    for (int i = 0; i < n; ++i) {
        if (i > 0) {
            ++tick;
            while (r.uniform() < dropFraction) ++tick;  // lost: the next tick is the next frame
        }
        const double t = static_cast<double>(tick) / scene.frameRate;
        scene.frameTimes.push_back(t);
        scene.timestamps.push_back(t + jitterMs * 1e-3 * r.gaussian());
        scene.wallPoses[static_cast<size_t>(i)] = scene.trajectory(t);
    }
}

double Scenario::frameTime(int i) const {
    return frameTimes.empty() ? i / frameRate : frameTimes.at(static_cast<size_t>(i));
}

double Scenario::timestamp(int i) const {
    return timestamps.empty() ? frameTime(i) : timestamps.at(static_cast<size_t>(i));
}

Pose Scenario::poseAt(double time) const {
    if (trajectory) return trajectory(time);
    if (wallPoses.empty()) throw std::logic_error("scenario has no poses");
    // Between the per-frame poses: rotation by slerp, translation linearly.
    const double u = std::clamp(time * frameRate, 0.0, static_cast<double>(wallPoses.size() - 1));
    const auto i0 = static_cast<size_t>(std::floor(u));
    const size_t i1 = std::min(i0 + 1, wallPoses.size() - 1);
    const double a = u - static_cast<double>(i0);
    const Pose& p0 = wallPoses[i0];
    const Pose& p1 = wallPoses[i1];
    Pose p;
    p.R = Eigen::Quaterniond(p0.R).slerp(a, Eigen::Quaterniond(p1.R)).toRotationMatrix();
    p.t = (1 - a) * p0.t + a * p1.t;
    return p;
}

cv::Mat Scenario::renderFrame(int i) const {
    const auto& proj = rig.pair().projector;
    return renderFrame(i, composeProjectorImage(content, proj.width, proj.height, greenFramePx));
}

cv::Mat Scenario::renderFrame(int i, const cv::Mat& projectorImage) const {
    if (i < 0 || i >= frameCount()) throw std::out_of_range("scenario frame index out of range");
    // Each frame's noise from its own stream, so frame i does not depend on
    // which frames were rendered before it.
    Shot shot;
    shot.time = frameTime(i);
    shot.pose = wallPoses[static_cast<size_t>(i)];
    shot.poseAt = [this](double t) { return poseAt(t); };
    return rig.render(projectorImage, shot, detail::mixSeed(seed * 0x100000001b3ULL + static_cast<uint64_t>(i)));
}

}  // namespace keystone::sim
