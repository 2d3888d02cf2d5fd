// Saving what the camera sees: a replay scene directory (CONVENTIONS.md,
// "Replay scene directory") that `keystoned --replay` plays back, and
// single snapshots of the camera frame and the output image.
//
// Everything that touches the disk or a codec runs on the worker; the loop
// only hands over frames (reference-counted, never copied: a source
// delivers each frame in a buffer of its own) and keeps count. The
// directory is a descriptor (one a client passed, or one the daemon opened
// for root or its own user), and only fixed names are created below it.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>

#include "daemon/worker.hpp"
#include "drivers/replay_source.hpp"
#include "drivers/unique_fd.hpp"
#include "vision/camera.hpp"

namespace keystone::daemon {

// Lays out a scene directory below `dir` (which must be empty):
// calibration.yml, scene.yml and frames/. Blocking: run it on the worker.
// Throws std::runtime_error naming `label`.
void prepareSceneDirectory(int dir, const std::string& label, const vision::ProCamPair& pair,
                           const drivers::SceneInfo& scene);

class Recorder {
public:
    // Called on the loop when a frame could not be written: the recording
    // should be stopped with this reason.
    using OnError = std::function<void(const std::string& why)>;
    // Called on the loop when stop() is done: the frames written, and an
    // error when a frame write, the syncfs or the fsync failed.
    using OnStopped = std::function<void(uint64_t frames, const std::optional<std::string>& error)>;

    // `dir` is a prepared scene directory. At most `maxInFlight` frames are
    // queued on the worker; frames beyond that are dropped and counted.
    Recorder(Worker& worker, std::shared_ptr<drivers::UniqueFd> dir, std::string label, size_t maxInFlight,
             OnError onError);

    // Queues frames/NNNNNN.png (numbered without gaps over the frames
    // kept) or drops the frame; never blocks. Each frame is written to a
    // temporary name and renamed, so a crash leaves whole frames only;
    // frames are not fsynced one by one (an SD card could not keep up).
    void addFrame(const cv::Mat& bgr);
    // After the frames queued: syncfs and an fsync of frames/, then
    // `done` on the loop. The Recorder may be destroyed right after.
    void stop(OnStopped done);

    const std::string& dir() const { return label_; }
    uint64_t frames() const;   // written so far
    uint64_t dropped() const;  // not written: the worker was behind

private:
    struct State;
    Worker& worker_;
    std::shared_ptr<State> state_;
    std::string label_;
    size_t maxInFlight_;
};

// DIR/camera.png and DIR/output.png as one set: both are encoded and
// written into a temporary directory below DIR first, then renamed into
// place, so a snapshot that fails half-way leaves the previous set whole.
// An empty output image removes an older output.png (the set is the
// camera frame alone). Blocking: run it on the worker. Throws
// std::runtime_error naming `label`.
void writeSnapshot(int dir, const std::string& label, const cv::Mat& camera, const cv::Mat& output,
                   const cv::Mat& second = cv::Mat());

// PNG-encodes an image; throws std::runtime_error naming `label`.
std::string encodePng(const cv::Mat& image, const std::string& label);

}  // namespace keystone::daemon
