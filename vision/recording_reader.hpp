// The keys of a recorded calibration session (procam.yml of the crosses and
// of the Gray code method), read from FileStorage YAML text with each value
// checked where it is read: a missing key, a key of the wrong type or a
// value out of its range throws CalibrationError naming the file and key.
#pragma once

#include <string>
#include <opencv2/core.hpp>

#include "vision/camera.hpp"

namespace keystone::vision {

// Writes the camera's keys of calibration.yml (camera_width, camera_height,
// camera_matrix, camera_distortion) that both recordings carry.
void writeRecordedCamera(cv::FileStorage& fs, const CameraModel& camera);

class RecordingReader {
public:
    // `text`: the file's contents (the "%YAML:1.0" line may be left out);
    // `source`: the file's name, for errors.
    RecordingReader(const std::string& text, std::string source);

    double number(const char* key, double lo, double hi) const;
    int integer(const char* key, int lo, int hi) const;
    // The key's node (empty when absent).
    cv::FileNode node(const char* key) const { return fs_[key]; }
    const std::string& source() const { return source_; }

private:
    cv::FileStorage fs_;
    std::string source_;
};

}  // namespace keystone::vision
