// A recorded Gray code calibration session, solved again offline by
// `keystone-tool calibrate-procam --captures DIR`:
//
//   DIR/procam.yml      FileStorage YAML: method "graycode", the board
//                       (board_cols, board_rows: inner corners;
//                       board_square: metres), the code (projector_width,
//                       projector_height, code_period_px, code_phase_steps,
//                       code_gamma), poses, and the camera's keys of
//                       calibration.yml
//   DIR/pose_PP_FF.png  pose PP's frame FF, 8-bit BGR, FF in
//                       grayCodePatterns' order
//
// A session of seed 000's crosses (vision/procam_captures.hpp) has no
// `method` key. Pure: text in, text out; the files are the caller's.
#pragma once

#include <string>

#include "vision/graycode_solve.hpp"

namespace keystone::vision {

struct GrayCodeRecording {
    CameraModel camera;
    BoardSpec board;
    GrayCodeOptions code;
    int poses = 0;
};

std::string serializeGrayCodeRecording(const GrayCodeRecording& r);
// Throws CalibrationError naming `source` and the key.
GrayCodeRecording parseGrayCodeRecording(const std::string& text, const std::string& source);
// The recording's method: "graycode", or "crosses" where it names none.
// Throws CalibrationError for a method it does not know.
std::string recordedMethod(const std::string& text, const std::string& source);

}  // namespace keystone::vision
