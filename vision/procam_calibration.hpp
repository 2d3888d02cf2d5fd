// Projector-camera calibration with a plain card of known size (seed 000,
// Part 1). The camera is calibrated already; the projector's G = Kp [R | t]
// is found from projected crosses whose 3D positions are measured on the
// card:
//   1. per card pose, the projector shows the frames of calibrationPatterns():
//      full white (the card stands out from a darker background), all the
//      crosses, then one frame per bit of the cross index (a cross is lit
//      when its bit is set), which identifies every cross seen;
//   2. the card's four corners are found in the white frame at sub-pixel
//      precision and its pose follows from its size (cv::solvePnP, IPPE);
//   3. the crosses inside the card are located (sub-pixel centroids) and
//      identified, and their camera rays are intersected with the card plane;
//   4. G by the normalised DLT over all poses (outliers removed), then
//      decomposed into Kp, R, t.
// Pure: images in, numbers out.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "vision/camera.hpp"
#include "vision/region.hpp"

namespace keystone::vision {

// A grid of `cols` x `rows` crosses spread evenly over the projector image,
// `marginPx` from its edges; cross i sits at column i % cols, row i / cols.
struct CrossGrid {
    int width = 854;
    int height = 480;
    int cols = 16;
    int rows = 9;
    double marginPx = 30;
    int armPx = 9;        // half-length of each arm
    int thicknessPx = 4;  // stroke width, made odd (2 * (t / 2) + 1) so a cross is symmetric

    int count() const { return cols * rows; }
    // Projector pixel of cross i's centre (on a pixel centre, so the cross
    // is symmetric about it).
    Eigen::Vector2d centre(int i) const;
    // Frames needed to tell the crosses apart: ceil(log2(count)).
    int bits() const;
};

// The frames one card pose needs, in order: white, all crosses, then bit
// frames 0 .. bits()-1. 8-bit BGR, projector size.
std::vector<cv::Mat> calibrationPatterns(const CrossGrid& grid);

// The card's corners (TL TR BR BL as the camera sees it; the card is held
// roughly upright) in distorted camera pixels, from the white frame: the
// brightest large convex quadrilateral. Edges are located at sub-pixel
// precision along their normals, straightened by undistortion and
// intersected. nullopt when no card is found.
std::optional<Quad2> detectCardCorners(const cv::Mat& whiteFrame, const CameraModel& camera);

struct CardPose {
    Eigen::Matrix3d R;  // card frame -> camera frame (card corners at (+-w/2, +-h/2, 0))
    Eigen::Vector3d t;
    Plane plane;        // the card's plane in the camera frame
};

// The card's pose from its corners (distorted pixels) and size (metres).
std::optional<CardPose> estimateCardPose(const CameraModel& camera, const Quad2& corners,
                                         const Eigen::Vector2d& cardSize);

struct CrossObservation {
    int index;                // which cross of the grid
    Eigen::Vector2d camera;   // its centre, distorted camera pixels
};

// The crosses wholly inside the card, located in the all-crosses frame and
// identified by the bit frames (`frames` as calibrationPatterns orders them).
std::vector<CrossObservation> detectCrosses(const std::vector<cv::Mat>& frames, const Quad2& cardCorners,
                                            const CrossGrid& grid);

struct ProCamCalibration {
    ProCamPair pair;                   // the given camera and the recovered projector
    Eigen::Matrix<double, 3, 4> G;     // as estimated (|g3(0:3)| = 1)
    double reprojectionRmsPx = 0;      // over the inliers, projector pixels
    int points = 0;                    // inliers used
    int poses = 0;                     // card poses that contributed
};

// The whole procedure over several card poses (`captures[k]` holds the frames
// of calibrationPatterns for pose k). nullopt with fewer than 6 usable points
// or when the points do not determine G (all on one plane).
std::optional<ProCamCalibration> calibrateProCam(const CameraModel& camera, const CrossGrid& grid,
                                                 const std::vector<std::vector<cv::Mat>>& captures,
                                                 const Eigen::Vector2d& cardSize);

}  // namespace keystone::vision
