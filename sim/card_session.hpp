// A projector-camera calibration session on the simulated rig: the rig held
// still 3 m from a dark wall while a person holds a white card of known
// size in the projection, at one pose after another (seed 000's cardboard
// with projected crosses). Between poses the card is carried smoothly to
// the next; while held it trembles a little, as a hand does.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <vector>

#include "sim/rig.hpp"

namespace keystone::sim {

// One pose of the card: where in the projected picture its centre is (the
// projector image, -1 .. 1 each way from the centre), how far from the
// camera (metres, along its axis) and how it is turned (degrees: yaw turns
// its right edge away from the viewer, pitch its bottom edge, roll about
// its normal).
struct CardPlacement {
    double u = 0, v = 0;
    double depth = 1.2;
    double yawDeg = 0, pitchDeg = 0, rollDeg = 0;
};

struct CardSession {
    Eigen::Vector2d cardSize{0.45, 0.32};  // metres
    std::vector<CardPlacement> placements;
    double holdSeconds = 0.7;        // still at each pose
    double moveSeconds = 0.4;        // carried to the next
    double tremorMm = 0.25;          // hand tremor, translation amplitude
    double tremorDeg = 0.03;         // and rotation
    double seconds() const { return static_cast<double>(placements.size()) * (holdSeconds + moveSeconds); }
};

// The default session: 12 poses at 0.9 .. 1.8 m, turned up to 25 degrees,
// spread over the picture.
CardSession defaultCardSession();

// The Gray code session (sim scenario "graycode"): a printed checkerboard
// of 7x5 inner corners of 55 mm (its paper 0.55 x 0.44 m, corners far
// enough apart for a 320x240 camera) at the default session's
// placements, held 1.6 s at each (the 36 patterns, with settle_frames 0,
// take 1.3 s), with the same tremor.
CardSession printedBoardSession();
inline constexpr int kPrintedBoardCols = 7, kPrintedBoardRows = 5;
inline constexpr double kPrintedBoardSquare = 0.055;

// The rig's pose (wall in the camera frame) for the session: the wall 3 m
// ahead, facing the camera.
Pose cardSessionWall();

// The card's pose in the wall frame at time t (seconds; the session
// repeats), for WallLook::cardMotion. `pair` places the card in the
// projector's picture; `seed` sets the tremor's phases.
std::function<Pose(double)> cardMotion(const CardSession& session, const vision::ProCamPair& pair, uint64_t seed);

// Placement i's card pose, card frame -> camera frame, without tremor.
Pose cardInCamera(const CardSession& session, const vision::ProCamPair& pair, size_t i);

// A camera calibration session: a printed checkerboard (inner corners
// `inner`, squares of `squareMetres`, a margin of one square of paper
// round it) held by hand in front of the camera, pose after pose, carried
// between them the same way as the card.
struct BoardPlacement {
    double u = 0, v = 0;  // where the board's centre is in the camera image, -1 .. 1 each way
    double depth = 0.5;   // metres along the camera's axis
    double yawDeg = 0, pitchDeg = 0, rollDeg = 0;  // as CardPlacement's
};

struct BoardSession {
    cv::Size inner{9, 6};
    double squareMetres = 0.025;
    std::vector<BoardPlacement> placements;
    double holdSeconds = 0.4;
    double moveSeconds = 0.3;
    double tremorMm = 0.3;
    double tremorDeg = 0.04;
    cv::Size squares() const { return {inner.width + 1, inner.height + 1}; }
    // The paper: the squares and a one-square margin.
    Eigen::Vector2d paperSize() const {
        return {(inner.width + 3) * squareMetres, (inner.height + 3) * squareMetres};
    }
    double seconds() const { return static_cast<double>(placements.size()) * (holdSeconds + moveSeconds); }
};

// The default session: a 9x6 board of 25 mm squares at 14 poses,
// 0.34 .. 0.8 m, turned up to 35 degrees, into every corner of the view.
BoardSession defaultBoardSession();

// Placement i's board pose, board frame -> camera frame, without tremor.
Pose boardInCamera(const BoardSession& session, const vision::CameraModel& camera, size_t i);

// The board's pose in the wall frame (cardSessionWall) at time t, for
// WallLook::cardMotion; `seed` sets the tremor's phases.
std::function<Pose(double)> boardMotion(const BoardSession& session, const vision::CameraModel& camera,
                                        uint64_t seed);

}  // namespace keystone::sim
