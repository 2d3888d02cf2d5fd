// A new R, t in an existing calibration file's text, everything else kept
// as it was written (other keys, comments, the camera's and projector's
// numbers): what `calibrate refine` stores. Pure: text in, text out.
#pragma once

#include <Eigen/Core>
#include <string>

namespace keystone::vision {

// `existing` with its top-level R and t entries replaced by FileStorage
// matrices of the new values (appended when absent). The result is parsed
// back and must give the new R, t and the old file's other keys; throws
// CalibrationError naming `source` (and the key) when `existing` is not a
// calibration file whose R and t can be replaced so.
std::string replaceExtrinsics(const std::string& existing, const std::string& source, const Eigen::Matrix3d& R,
                              const Eigen::Vector3d& t);

}  // namespace keystone::vision
