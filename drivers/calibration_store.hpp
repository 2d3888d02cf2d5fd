// Reading and crash-safe writing of calibration.yml (CONVENTIONS.md). The
// format itself is vision/calibration.hpp's; this adds the file.
#pragma once

#include <string>

#include "vision/calibration.hpp"
#include "vision/camera.hpp"

namespace keystone::drivers {

// Reads and parses `path`. Throws std::runtime_error "Failed to read PATH:
// reason" when the file cannot be read, vision::CalibrationError (naming
// PATH and the key) when its content is bad.
vision::ProCamPair loadCalibrationFile(const std::string& path);

// Writes the pair to `path` atomically (the old file or the new one, never a
// torn one). Throws std::runtime_error naming the path on failure.
void saveCalibrationFile(const std::string& path, const vision::ProCamPair& pair);

}  // namespace keystone::drivers
