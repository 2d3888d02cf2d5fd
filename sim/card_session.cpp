#include "sim/card_session.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

#include "sim/random.hpp"

namespace keystone::sim {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

double smoothStep(double u) {
    if (u <= 0) return 0;
    if (u >= 1) return 1;
    return 0.5 - 0.5 * std::cos(std::numbers::pi * u);
}

}  // namespace

CardSession defaultCardSession() {
    CardSession s;
    // Near and far, turned each way, the card's centre in every part of the
    // picture: what a person guided by "closer", "left edge nearer" and
    // "towards the top left" ends up holding.
    s.placements = {
        {0.0, 0.0, 1.10, 0, 0, 0},       {-0.45, -0.35, 1.30, 25, 0, 3},  {0.45, -0.35, 1.20, -25, 5, -2},
        {-0.40, 0.40, 1.50, 0, 20, 0},   {0.40, 0.40, 1.00, 15, -20, 4},  {0.0, 0.0, 1.75, -10, 10, 0},
        {-0.50, 0.0, 0.90, -20, -10, -3}, {0.50, 0.0, 1.60, 20, 15, 2},   {0.0, -0.45, 1.40, 5, -22, 0},
        {0.0, 0.45, 1.25, -5, 22, -4},   {-0.35, -0.30, 1.80, 18, -12, 0}, {0.35, 0.35, 0.95, -18, 12, 5},
    };
    return s;
}

CardSession printedBoardSession() {
    CardSession s = defaultCardSession();
    s.cardSize = {(kPrintedBoardCols + 3) * kPrintedBoardSquare, (kPrintedBoardRows + 3) * kPrintedBoardSquare};
    s.holdSeconds = 1.6;
    return s;
}

Pose cardSessionWall() {
    Pose wall;
    wall.R = Eigen::Matrix3d::Identity();
    wall.t = Eigen::Vector3d(0, 0, 3.0);
    return wall;
}

Pose cardInCamera(const CardSession& session, const vision::ProCamPair& pair, size_t i) {
    const CardPlacement& p = session.placements.at(i);
    // The ray of the projector pixel the card's centre is at, followed to
    // the placement's depth in the camera frame.
    const auto& proj = pair.projector;
    const Eigen::Vector2d xp(0.5 * (proj.width - 1) * (1 + 0.8 * p.u), 0.5 * (proj.height - 1) * (1 + 0.8 * p.v));
    const Eigen::Vector3d dir = pair.R.transpose() * (proj.K.inverse() * xp.homogeneous());
    const Eigen::Vector3d origin = pair.projectorCentre();
    const double s = (p.depth - origin.z()) / dir.z();
    Pose card;
    card.t = origin + s * dir;
    card.R = (Eigen::AngleAxisd(-p.yawDeg * kDeg, Eigen::Vector3d::UnitY()) *
              Eigen::AngleAxisd(p.pitchDeg * kDeg, Eigen::Vector3d::UnitX()) *
              Eigen::AngleAxisd(p.rollDeg * kDeg, Eigen::Vector3d::UnitZ()))
                 .toRotationMatrix();
    return card;
}

namespace {

// Poses (card frame -> wall frame) held one after another, each for
// holdSeconds and carried smoothly to the next over moveSeconds, with a
// hand's tremor on top; the sequence repeats.
std::function<Pose(double)> heldMotion(std::vector<Pose> poses, double holdSeconds, double moveSeconds,
                                       double tremorMm, double tremorDeg, uint64_t seed) {
    detail::Random r(seed ^ 0xca7d5e55ULL);
    double f[6], ph[6];
    for (int k = 0; k < 6; ++k) {
        f[k] = r.uniform(7.0, 12.0);
        ph[k] = r.uniform(0, 2 * std::numbers::pi);
    }
    const double period = holdSeconds + moveSeconds;
    const double total = static_cast<double>(poses.size()) * period;
    return [=](double t) {
        if (poses.empty()) return Pose{};
        double u = std::fmod(t, total);
        if (u < 0) u += total;
        const auto i = std::min(poses.size() - 1, static_cast<size_t>(u / period));
        const double within = u - static_cast<double>(i) * period;
        const Pose& a = poses[i];
        const Pose& b = poses[(i + 1) % poses.size()];
        Pose p = a;
        if (within > holdSeconds) {
            const double w = smoothStep((within - holdSeconds) / moveSeconds);
            p.R = Eigen::Quaterniond(a.R).slerp(w, Eigen::Quaterniond(b.R)).toRotationMatrix();
            p.t = (1 - w) * a.t + w * b.t;
        }
        // Tremor: a few sinusoids in the 7-12 Hz band.
        const auto wave = [&](int k) { return std::sin(2 * std::numbers::pi * f[k] * t + ph[k]); };
        const Eigen::Vector3d dt = 1e-3 * tremorMm * Eigen::Vector3d(wave(0), wave(1), 0.5 * wave(2));
        const Eigen::Matrix3d dR = (Eigen::AngleAxisd(tremorDeg * kDeg * wave(3), Eigen::Vector3d::UnitX()) *
                                    Eigen::AngleAxisd(tremorDeg * kDeg * wave(4), Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(tremorDeg * kDeg * wave(5), Eigen::Vector3d::UnitZ()))
                                       .toRotationMatrix();
        p.R = p.R * dR;
        p.t += dt;
        return p;
    };
}

}  // namespace

std::function<Pose(double)> cardMotion(const CardSession& session, const vision::ProCamPair& pair, uint64_t seed) {
    const Pose wall = cardSessionWall();
    std::vector<Pose> poses;
    for (size_t i = 0; i < session.placements.size(); ++i) {
        const Pose c = cardInCamera(session, pair, i);
        poses.push_back({wall.R.transpose() * c.R, wall.toWall(c.t)});
    }
    return heldMotion(std::move(poses), session.holdSeconds, session.moveSeconds, session.tremorMm,
                      session.tremorDeg, seed);
}

BoardSession defaultBoardSession() {
    BoardSession s;
    // What a person guided by "tilt left", "closer" and "corners of the view
    // not covered" shows: the board near and far, turned each way by 20-35
    // degrees, and carried into every corner of the view.
    s.placements = {
        {0.0, 0.0, 0.45, 0, 0, 0},         {0.0, 0.0, 0.34, 0, 25, 0},      {-0.6, -0.55, 0.65, 25, 10, 4},
        {0.6, -0.55, 0.65, -25, 10, -3},   {-0.6, 0.55, 0.65, 25, -12, -5}, {0.6, 0.55, 0.65, -25, -12, 3},
        {0.0, 0.0, 0.36, 0, -25, 2},       {-0.3, 0.0, 0.42, 35, 0, 0},     {0.3, 0.0, 0.42, -35, 0, -2},
        {0.0, -0.6, 0.70, 10, 25, 0},      {0.0, 0.6, 0.70, -10, -25, 0},   {-0.65, 0.0, 0.70, -20, 15, 6},
        {0.65, 0.0, 0.70, 20, -15, -6},    {0.0, 0.0, 0.80, 15, 15, 0},
    };
    return s;
}

Pose boardInCamera(const BoardSession& session, const vision::CameraModel& camera, size_t i) {
    const BoardPlacement& p = session.placements.at(i);
    const Eigen::Vector2d x(0.5 * (camera.width - 1) * (1 + 0.8 * p.u), 0.5 * (camera.height - 1) * (1 + 0.8 * p.v));
    const Eigen::Vector3d dir = camera.K.inverse() * x.homogeneous();
    Pose board;
    board.t = p.depth / dir.z() * dir;
    board.R = (Eigen::AngleAxisd(-p.yawDeg * kDeg, Eigen::Vector3d::UnitY()) *
               Eigen::AngleAxisd(p.pitchDeg * kDeg, Eigen::Vector3d::UnitX()) *
               Eigen::AngleAxisd(p.rollDeg * kDeg, Eigen::Vector3d::UnitZ()))
                  .toRotationMatrix();
    return board;
}

std::function<Pose(double)> boardMotion(const BoardSession& session, const vision::CameraModel& camera,
                                        uint64_t seed) {
    const Pose wall = cardSessionWall();
    std::vector<Pose> poses;
    for (size_t i = 0; i < session.placements.size(); ++i) {
        const Pose c = boardInCamera(session, camera, i);
        poses.push_back({wall.R.transpose() * c.R, wall.toWall(c.t)});
    }
    return heldMotion(std::move(poses), session.holdSeconds, session.moveSeconds, session.tremorMm,
                      session.tremorDeg, seed);
}

}  // namespace keystone::sim
