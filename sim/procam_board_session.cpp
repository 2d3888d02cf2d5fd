#include "sim/procam_board_session.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <random>

#include "sim/random.hpp"
#include "sim/scenario.hpp"

namespace keystone::sim {

Rig procamSessionRig(int cameraWidth, int cameraHeight, double noiseSigma, uint64_t seed) {
    ScenarioOptions o;
    o.cameraWidth = cameraWidth;
    o.cameraHeight = cameraHeight;
    o.noiseSigma = noiseSigma;
    o.seed = seed;
    o.frames = 1;
    const Scenario scene = makeScenario("card", o);
    // The target is still while a pose's sequence plays: one instant per
    // frame, no exposure to integrate.
    RigOptics optics = scene.rig.optics();
    optics.exposureMs = 0;
    optics.readoutMs = 0;
    WallLook look = scene.rig.look();
    look.cardMotion = nullptr;
    return scene.rig.withOptics(optics).withLook(look);
}

Rig heldTargetRig(const Rig& rig, const ProCamBoardSession& session, HeldTarget target, size_t i, uint64_t seed,
                  const PoseHolding& holding) {
    const Pose wall = cardSessionWall();
    const Pose c = cardInCamera(session.card, rig.pair(), i);
    WallLook look = rig.look();
    look.cardMotion = nullptr;
    look.cardPose = {wall.R.transpose() * c.R, wall.toWall(c.t)};
    if (target == HeldTarget::PrintedBoard) {
        look.cardSize = session.paperSize();
        look.cardChecker = {session.board.inner.width + 1, session.board.inner.height + 1};
        look.cardSquare = session.board.squareMetres;
    } else {
        look.cardSize = session.card.cardSize;
        look.cardChecker = {0, 0};
        look.cardSquare = 0;
    }
    if (holding.tremor) {
        // The one placement, held for good, with the hand's tremor on it.
        CardSession held = session.card;
        held.placements = {session.card.placements.at(i)};
        held.holdSeconds = 1e6;
        look.cardMotion = cardMotion(held, rig.pair(), seed + i);
    }
    return rig.withLook(look);
}

std::vector<cv::Mat> renderStillPose(const Rig& rig, const ProCamBoardSession& session, HeldTarget target, size_t i,
                                     const std::vector<cv::Mat>& patterns, uint64_t seed,
                                     const PoseHolding& holding) {
    const Pose wall = cardSessionWall();
    const Rig posed = heldTargetRig(rig, session, target, i, seed, holding);
    std::vector<cv::Mat> frames;
    frames.reserve(patterns.size());
    for (size_t f = 0; f < patterns.size(); ++f) {
        Shot shot;
        shot.time = static_cast<double>(f) * holding.frameSeconds;
        shot.pose = wall;
        frames.push_back(posed.render(patterns[f], shot, detail::mixSeed(seed * 0x9e3779b97f4a7c15ULL + i * 1000 + f)));
    }
    return frames;
}

PairError pairError(const vision::ProCamPair& truth, const vision::ProCamPair& result, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> ux(0, truth.projector.width - 1), uy(0, truth.projector.height - 1),
        depth(0.8, 3.0);
    const Eigen::Matrix<double, 3, 4> G = result.G();
    PairError e;
    const int n = 2000;
    for (int k = 0; k < n; ++k) {
        const Eigen::Vector2d xp(ux(rng), uy(rng));
        const Eigen::Vector3d dirP = truth.projector.K.inverse() * xp.homogeneous();
        const Eigen::Vector3d X = truth.R.transpose() * (depth(rng) * dirP - truth.t);
        const Eigen::Vector3d q = G * X.homogeneous();
        const double d = (q.head<2>() / q.z() - xp).norm();
        e.backProjectionMeanPx += d / n;
        e.backProjectionWorstPx = std::max(e.backProjectionWorstPx, d);
    }
    e.rotationDeg = Eigen::AngleAxisd(result.R * truth.R.transpose()).angle() * 180 / std::numbers::pi;
    e.translationMm = (result.t - truth.t).norm() * 1e3;
    return e;
}

}  // namespace keystone::sim
