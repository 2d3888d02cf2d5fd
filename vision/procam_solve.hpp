// Solving a projector-camera calibration from card views (seed 000's method,
// refined). A view is one pose of the card: its corners in the camera and
// the projected crosses seen on it (vision/procam_calibration.hpp finds
// both). The solve:
//   1. each card's pose from its corners and size (IPPE);
//   2. every cross's 3D point, its camera ray met with the card's plane;
//      G by the normalised DLT, gross outliers (misread crosses) dropped;
//   3. a bundle adjustment over the projector (fx, fy, cx, cy, R, t; no
//      skew, no distortion) and every card's pose, minimising in the camera
//      image both the card corners' reprojection and the crosses' (each
//      cross's projector ray met with its card, projected into the camera).
//      The crosses then also steady the card's tilt, which four corners
//      alone fix poorly when the card faces the camera;
//   4. some crosses are held out of 2 and 3: their back-projection error
//      (camera ray met with the refined card, through G, against the pixel
//      the projector drew them at) says how well the result predicts what
//      it was not fitted to; then 2 and 3 are run again on every cross
//      for the pair returned.
// Pure: observations in, numbers out.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "vision/procam_calibration.hpp"

namespace keystone::vision {

struct ProCamView {
    Quad2 corners;                          // TL TR BR BL, distorted camera px
    std::vector<CrossObservation> crosses;  // identified crosses on the card
};

struct ProCamSolveOptions {
    // Cross k of view v is held out when (7 k + v) % holdOutEvery == 0
    // (0: none held out).
    int holdOutEvery = 5;
    // After the held-out crosses are measured, fit again with them: the
    // pair, G, cards and fit figures are then the fit on every cross, the
    // held-out figures those of the fit without them.
    bool refitAll = true;
    int iterations = 30;  // Levenberg-Marquardt steps at most
    // A view that fits far worse than the others (a card reaching out of
    // the projected light: its lit outline, cut by the picture's edge, is
    // taken for the card's) is dropped and the pair solved again: when its
    // camera-px RMS is above both dropViewFactor times the views' median
    // and dropViewMinPx; a quarter of the views at most, the worst first
    // (dropViewFactor 0: none).
    double dropViewFactor = 3.0;
    double dropViewMinPx = 0.2;
};

struct ProCamSolution {
    ProCamPair pair;  // the given camera, the recovered projector
    Eigen::Matrix<double, 3, 4> G;
    std::vector<CardPose> cards;  // refined, per view
    int views = 0;
    int points = 0;               // crosses fitted
    int outliers = 0;             // crosses dropped as misread
    double dltRmsPx = 0;          // the DLT's projector-pixel RMS before refinement
    double fitRmsCameraPx = 0;    // corners and fitted crosses after refinement, camera px
    std::vector<double> viewRmsCameraPx;  // per view solved
    std::vector<int> viewIndex;           // per view solved, its index in the views given
    std::vector<int> droppedViews;        // views given that were dropped as not fitting
    // Held-out crosses' back-projection error, projector px.
    int heldOut = 0;
    double heldOutMeanPx = 0, heldOutRmsPx = 0, heldOutMaxPx = 0;
};

// nullopt with `*why` set when the views do not determine the pair (fewer
// than 2 views with crosses, fewer than 12 crosses, all on one plane).
std::optional<ProCamSolution> solveProCam(const CameraModel& camera, const CrossGrid& grid,
                                          const Eigen::Vector2d& cardSize, const std::vector<ProCamView>& views,
                                          const ProCamSolveOptions& options, std::string* why);

}  // namespace keystone::vision
