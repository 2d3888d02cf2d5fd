// Where camera frames come from: the replay of a scene directory, the
// simulated rig, V4L2 or libcamera. The pipeline never knows which.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>

namespace keystone::drivers {

struct Frame {
    cv::Mat image;          // BGR8, camera size
    uint64_t sequence = 0;  // 0, 1, 2, ... as delivered by the source
    double timestamp = 0;   // seconds, monotonic within a session
};

// The camera went away (unplugged: ENODEV, a hang-up on its fd, libcamera's
// cameraRemoved) or is not there yet. The daemon drops the source and
// opens it again later.
class DeviceLost : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

class FrameSource {
public:
    virtual ~FrameSource() = default;
    virtual std::string describe() const = 0;
    // A file descriptor that becomes readable when a frame is ready, for
    // the daemon's event loop; -1 when frames are always ready (replay).
    virtual int pollFd() const { return -1; }
    // Counts the openings of a device: a re-opened device may get the same
    // fd number as the one it replaces, so whoever watches pollFd() keys
    // its watch on (fd, generation), never on the number alone.
    virtual uint64_t generation() const { return 0; }
    // The frame rate the device itself says it runs at; 0 when it does not
    // say (timer-paced sources).
    virtual double frameRate() const { return 0; }
    // What the camera was set to (controls, exposure), for `status`; null
    // for sources without settings.
    virtual nlohmann::json report() const { return nullptr; }
    // The next frame. Returns false at the end of a finite source; throws
    // std::runtime_error naming the source on a failure that ends it.
    virtual bool next(Frame* frame) = 0;
};

}  // namespace keystone::drivers
