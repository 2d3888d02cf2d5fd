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

std::function<Pose(double)> cardMotion(const CardSession& session, const vision::ProCamPair& pair, uint64_t seed) {
    const Pose wall = cardSessionWall();
    std::vector<Pose> poses;
    for (size_t i = 0; i < session.placements.size(); ++i) {
        const Pose c = cardInCamera(session, pair, i);
        poses.push_back({wall.R.transpose() * c.R, wall.toWall(c.t)});
    }
    detail::Random r(seed ^ 0xca7d5e55ULL);
    double f[6], ph[6];
    for (int k = 0; k < 6; ++k) {
        f[k] = r.uniform(7.0, 12.0);
        ph[k] = r.uniform(0, 2 * std::numbers::pi);
    }
    const double period = session.holdSeconds + session.moveSeconds;
    const double total = session.seconds();
    return [=](double t) {
        if (poses.empty()) return Pose{};
        double u = std::fmod(t, total);
        if (u < 0) u += total;
        const auto i = std::min(poses.size() - 1, static_cast<size_t>(u / period));
        const double within = u - static_cast<double>(i) * period;
        const Pose& a = poses[i];
        const Pose& b = poses[(i + 1) % poses.size()];
        Pose p = a;
        if (within > session.holdSeconds) {
            const double w = smoothStep((within - session.holdSeconds) / session.moveSeconds);
            p.R = Eigen::Quaterniond(a.R).slerp(w, Eigen::Quaterniond(b.R)).toRotationMatrix();
            p.t = (1 - w) * a.t + w * b.t;
        }
        // Tremor: a few sinusoids in the 7-12 Hz band.
        const auto wave = [&](int k) { return std::sin(2 * std::numbers::pi * f[k] * t + ph[k]); };
        const Eigen::Vector3d dt = 1e-3 * session.tremorMm * Eigen::Vector3d(wave(0), wave(1), 0.5 * wave(2));
        const Eigen::Matrix3d dR = (Eigen::AngleAxisd(session.tremorDeg * kDeg * wave(3), Eigen::Vector3d::UnitX()) *
                                    Eigen::AngleAxisd(session.tremorDeg * kDeg * wave(4), Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(session.tremorDeg * kDeg * wave(5), Eigen::Vector3d::UnitZ()))
                                       .toRotationMatrix();
        p.R = p.R * dR;
        p.t += dt;
        return p;
    };
}

}  // namespace keystone::sim
