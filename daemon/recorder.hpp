// Saving what the camera sees: a replay scene directory (CONVENTIONS.md,
// "Replay scene directory") that `keystoned --replay` plays back, and
// single snapshots of the camera frame and the output image.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

#include "drivers/replay_source.hpp"
#include "vision/camera.hpp"

namespace keystone::daemon {

class Recorder {
public:
    // Creates DIR (it must not exist, or be empty) with calibration.yml,
    // scene.yml and frames/. Throws std::runtime_error naming the path.
    Recorder(const std::string& dir, const vision::ProCamPair& pair, const drivers::SceneInfo& scene);

    // Writes frames/NNNNNN.png. Each frame is written to a temporary name
    // and renamed, so a crash leaves whole frames only; frames are not
    // fsynced one by one (an SD card could not keep up), stop() syncs them.
    // Throws std::runtime_error naming the file.
    void addFrame(const cv::Mat& bgr);
    // Syncs the frames directory. Returns the number of frames written.
    uint64_t stop();

    const std::string& dir() const { return dir_; }
    uint64_t frames() const { return frames_; }

private:
    std::string dir_;
    uint64_t frames_ = 0;
};

// DIR/camera.png and DIR/output.png, each written atomically; DIR is created
// when missing. An empty image is not written. Throws std::runtime_error.
void writeSnapshot(const std::string& dir, const cv::Mat& camera, const cv::Mat& output);

// PNG-encodes and writes a file atomically (drivers::writeFileAtomic).
void writePngAtomic(const std::string& path, const cv::Mat& image);

}  // namespace keystone::daemon
