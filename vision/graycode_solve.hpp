// The projector-camera calibration with a printed checkerboard and
// structured light (vision/graycode.hpp), solved as Moreno and Taubin do:
// the board's corners in the projector image (local homographies) make the
// projector a camera that "saw" the board, so
//   1. OpenCV's calibrateCamera gives the projector's intrinsics (no
//      distortion: the calibration file's projector has none) from the
//      board's corners and their projector pixels;
//   2. stereoCalibrate, with the camera's intrinsics (calibrated before)
//      and the projector's fixed, gives R and t, camera -> projector
//      (X_p = R X_c + t, as CONVENTIONS.md has it);
//   3. a joint Levenberg-Marquardt over the projector's intrinsics, R, t
//      and every board pose, the camera fixed, minimises both images'
//      reprojection errors together (step 1 fits the projector alone, and
//      step 2 keeps its intrinsics).
// Some corners are held out of the projector's side of the fit: their
// back-projection error (the board's corner, placed by the camera's view
// of the board, through G, against its decoded projector pixel) is what
// is reported; then the pair is fitted again on every corner.
// Pure: observations in, numbers out.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "vision/camera.hpp"
#include "vision/graycode.hpp"

namespace keystone::vision {

struct BoardSpec {
    cv::Size inner{9, 6};        // inner corners
    double squareMetres = 0.04;  // side of a square
};

// One pose of the board: its inner corners in the camera (distorted px,
// row-major) and, where decoded, in the projector.
struct GrayCodeView {
    std::vector<Eigen::Vector2d> camera;
    std::vector<std::optional<Eigen::Vector2d>> projector;
};

// A pose from its frames (grayCodePatterns' order): the corners from the
// white frame (findBoardCorners), the sequence decoded, the corners
// carried into the projector. nullopt when the board is not found.
std::optional<GrayCodeView> grayCodeView(const std::vector<cv::Mat>& frames, const CameraModel& camera,
                                         const BoardSpec& board, const GrayCodeOptions& code);

struct GrayCodeSolveOptions {
    // Corner k of view v is held out when (7 k + v) % holdOutEvery == 0
    // (0: none).
    int holdOutEvery = 5;
    bool refitAll = true;  // refit on every corner after the held-out ones are measured
    bool jointRefine = true;  // step 3
    int minCorners = 12;      // decoded corners a view needs to count
};

struct GrayCodeSolution {
    ProCamPair pair;  // the given camera, the recovered projector
    Eigen::Matrix<double, 3, 4> G;
    int views = 0;
    int points = 0;                  // corners in the projector fit
    double projectorRmsPx = 0;       // calibrateCamera's, projector px
    double stereoRmsPx = 0;          // stereoCalibrate's
    double fitRmsPx = 0;             // after the joint refinement, both images
    int heldOut = 0;
    double heldOutMeanPx = 0, heldOutRmsPx = 0, heldOutMaxPx = 0;  // projector px
};

// nullopt with `*why` set when the views do not determine the pair (fewer
// than 3 usable views, OpenCV's solvers failing).
std::optional<GrayCodeSolution> solveGrayCode(const CameraModel& camera, int projectorWidth, int projectorHeight,
                                              const BoardSpec& board, const std::vector<GrayCodeView>& views,
                                              const GrayCodeSolveOptions& options, std::string* why);

}  // namespace keystone::vision
