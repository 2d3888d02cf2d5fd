// The projector-camera calibration's two methods on the same simulated
// poses: the rig of the "card" scenario (still, 3 m from a dark wall, the
// projector lighting the room), and at each placement of a CardSession
// either the plain card (seed 000's crosses, vision/procam_calibration.hpp)
// or a printed checkerboard on paper of the same size (the Gray code
// method, vision/graycode.hpp), held still while the projector plays the
// method's sequence. The camera's effects are the rig's: sensor noise,
// optical blur, projector defocus and vignetting, lens distortion.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "sim/card_session.hpp"
#include "sim/rig.hpp"
#include "vision/graycode_solve.hpp"

namespace keystone::sim {

struct ProCamBoardSession {
    CardSession card = defaultCardSession();  // the placements and the plain card's size
    // The printed board: 9x6 inner corners of 40 mm; its paper (squares and
    // a one-square margin) 0.48 x 0.36 m, about the card's size.
    vision::BoardSpec board{{9, 6}, 0.04};
    Eigen::Vector2d paperSize() const {
        return {(board.inner.width + 3) * board.squareMetres, (board.inner.height + 3) * board.squareMetres};
    }
};

// The rig: the "card" scenario's, camera `cameraWidth` x `cameraHeight`,
// sensor noise `noiseSigma` grey levels, seeded.
Rig procamSessionRig(int cameraWidth, int cameraHeight, double noiseSigma, uint64_t seed);

enum class HeldTarget { PlainCard, PrintedBoard };

// How the target is held while a pose's sequence plays: at rest (on a
// stand, leaning on something), or by hand with the session's tremor
// (0.25 mm, 0.03 degrees at 7-12 Hz), frame f taken at f * frameSeconds
// (the daemon shows each pattern for settle_frames + 1 frames: 0.1 s at 30
// fps with the default 2).
struct PoseHolding {
    bool tremor = false;
    double frameSeconds = 0.1;
};

// The rig with the target at placement `i` (render it with the wall of
// cardSessionWall(); with the tremor, at the frame's time).
Rig heldTargetRig(const Rig& rig, const ProCamBoardSession& session, HeldTarget target, size_t i, uint64_t seed,
                  const PoseHolding& holding = {});

// The camera's frames of `patterns` with the target at placement `i`; each
// frame's noise from its own seed.
std::vector<cv::Mat> renderStillPose(const Rig& rig, const ProCamBoardSession& session, HeldTarget target, size_t i,
                                     const std::vector<cv::Mat>& patterns, uint64_t seed,
                                     const PoseHolding& holding = {});

struct PairError {
    double backProjectionMeanPx = 0;   // random projector pixels at 0.8-3 m, through the result's G
    double backProjectionWorstPx = 0;
    double rotationDeg = 0;            // angle of R_result R_truth^T
    double translationMm = 0;
};

// `result` against `truth`: 2000 random projector pixels (seeded), each
// cast 0.8-3 m into the room by the true pair and projected back through
// the result's G.
PairError pairError(const vision::ProCamPair& truth, const vision::ProCamPair& result, uint64_t seed = 5);

}  // namespace keystone::sim
