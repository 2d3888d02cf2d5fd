// The camera's keys of calibration.yml (CONVENTIONS.md) written into an
// existing file: camera_width, camera_height, camera_matrix and
// camera_distortion replaced, every other key kept in its order. Used by
// keystone-tool calibrate-camera and the daemon's live camera calibration;
// the whole pair's keys so by the daemon's projector calibration.
#pragma once

#include <string>

#include "vision/camera.hpp"

namespace keystone::drivers {

// The new file's text: the camera keys, then every other key of
// `existing` (a FileStorage YAML text, empty when there is no file).
// Throws std::runtime_error naming `path` when `existing` is not a
// FileStorage YAML map.
std::string mergeCameraKeys(const std::string& existing, const std::string& path, const vision::CameraModel& camera);

// Reads `path` (when it exists), merges and writes it atomically: the old
// file or the new one, never a torn one. Throws std::runtime_error naming
// the path; on a failure the file is as it was.
void saveCameraKeys(const std::string& path, const vision::CameraModel& camera);

// The same for the whole pair (`calibrate projector`): every key of
// calibration.yml written, the file's other keys kept in their order.
std::string mergePairKeys(const std::string& existing, const std::string& path, const vision::ProCamPair& pair);
void savePairKeys(const std::string& path, const vision::ProCamPair& pair);

}  // namespace keystone::drivers
