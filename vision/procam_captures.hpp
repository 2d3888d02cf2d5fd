// A recorded projector-camera calibration session (`calibrate projector
// --record DIR`), so that it can be solved again offline (`keystone-tool
// calibrate-procam --captures DIR`), shared or attached to a bug report:
//
//   DIR/procam.yml             FileStorage YAML: card_width, card_height
//                              (metres), the cross grid (projector_width,
//                              projector_height, grid_cols, grid_rows,
//                              grid_margin_px, grid_arm_px,
//                              grid_thickness_px), poses, and the camera's
//                              keys of calibration.yml
//   DIR/pose_PP_FF.png         pose PP's frame FF, 8-bit BGR: frames 0 ..
//                              bits + 1 as calibrationPatterns orders them,
//                              then the closing white frame
//
// Pure: text in, text out; the files are the caller's.
#pragma once

#include <Eigen/Core>
#include <string>

#include <optional>
#include <vector>

#include "vision/procam_solve.hpp"

namespace keystone::vision {

struct ProCamRecording {
    CameraModel camera;
    CrossGrid grid;
    Eigen::Vector2d cardSize = Eigen::Vector2d::Zero();
    int poses = 0;
};

std::string serializeProCamRecording(const ProCamRecording& r);
// Throws CalibrationError naming `source` and the key.
ProCamRecording parseProCamRecording(const std::string& text, const std::string& source);
// "pose_PP_FF.png".
std::string procamFrameName(int pose, int frame);

// A recorded pose as the live session takes it: the card's corners from the
// first white frame, averaged with the closing white frame's when that is
// there and agrees within `movedPx`; the crosses from the pattern frames.
// nullopt when the card is not found.
std::optional<ProCamView> recordedView(const std::vector<cv::Mat>& frames, const CameraModel& camera,
                                       const CrossGrid& grid, double movedPx = 0.8);

}  // namespace keystone::vision
