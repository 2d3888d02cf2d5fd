// The calibration file of CONVENTIONS.md (OpenCV FileStorage YAML). Pure:
// text in, text out; reading and atomic writing of files are in drivers/.
#pragma once

#include <stdexcept>
#include <string>

#include "vision/camera.hpp"

namespace keystone::vision {

// A bad calibration: names the file and the key. what() reads
// "<file>: <key>: <reason>"; when the whole file is bad (not YAML, empty) the
// key is empty and what() reads "<file>: <reason>".
class CalibrationError : public std::runtime_error {
public:
    CalibrationError(std::string file, std::string key, const std::string& reason);
    const std::string& file() const { return file_; }
    const std::string& key() const { return key_; }

private:
    std::string file_;
    std::string key_;
};

// Parses calibration YAML; `source` names the file in errors. Extra keys are
// ignored. A missing key, a wrong type or shape, a non-finite number, a
// non-positive size, an intrinsics matrix that is not one (focal lengths > 0,
// last row 0 0 1, zeros below the diagonal), or an R that is not a rotation
// (R^T R = I within 1e-6, det +1) throws. camera_distortion may be 1x5 or
// 5x1 and t 3x1 or 1x3 (OpenCV's tools write either).
ProCamPair parseCalibration(const std::string& text, const std::string& source);

// The camera keys alone, checked as parseCalibration checks them: a file
// that `keystone-tool calibrate-camera` wrote before the projector was
// calibrated. `*projectorKeys` (when given) says whether any of the
// projector's keys is there.
CameraModel parseCameraCalibration(const std::string& text, const std::string& source,
                                   bool* projectorKeys = nullptr);

// Serialises to FileStorage YAML with exactly the keys of CONVENTIONS.md.
std::string serializeCalibration(const ProCamPair& pair);

}  // namespace keystone::vision
