// Reading and crash-safe writing of calibration.yml (CONVENTIONS.md), and
// what the daemon does with a state file it cannot use. The format itself
// is vision/calibration.hpp's; this adds the file.
//
// Two failures are told apart. A file that was read and is bad (a parse or
// validation error) will stay bad: it is set aside as PATH.corrupt.N, the
// first N not taken, so the next start does not fail on it again and no
// earlier copy is overwritten. A file that could not be read at all (EIO on
// a flaky SD card, EISDIR, EACCES) may read fine next time: it is kept where
// it is, and the caller reports it and tries again later.
#pragma once

#include <stdexcept>
#include <string>

#include "vision/calibration.hpp"
#include "vision/camera.hpp"

namespace keystone::drivers {

// A file that could not be read, as opposed to read and found bad.
// what(): "Failed to read PATH: reason".
class UnreadableFile : public std::runtime_error {
public:
    explicit UnreadableFile(const std::string& message) : std::runtime_error(message) {}
};

// The whole file; throws UnreadableFile.
std::string readStateFile(const std::string& path);

// Reads and parses `path`. Throws UnreadableFile when the file cannot be
// read, vision::CalibrationError (naming PATH and the key) when its content
// is bad.
vision::ProCamPair loadCalibrationFile(const std::string& path);

// Writes the pair to `path` atomically (the old file or the new one, never a
// torn one). Throws std::runtime_error naming the path on failure.
void saveCalibrationFile(const std::string& path, const vision::ProCamPair& pair);

// Renames `path` to PATH.corrupt.N for the first N from 1 that does not
// exist, never replacing a file; returns the new name. Throws
// std::runtime_error naming both paths when the rename fails.
std::string setAsideCorrupt(const std::string& path);

}  // namespace keystone::drivers
