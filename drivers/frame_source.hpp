// Where camera frames come from: the replay of a scene directory, the
// simulated rig, V4L2 or libcamera. The pipeline never knows which.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

namespace keystone::drivers {

struct Frame {
    cv::Mat image;          // BGR8, camera size
    uint64_t sequence = 0;  // 0, 1, 2, ... as delivered by the source
    double timestamp = 0;   // seconds, monotonic within a session
};

class FrameSource {
public:
    virtual ~FrameSource() = default;
    virtual std::string describe() const = 0;
    // A file descriptor that becomes readable when a frame is ready, for
    // the daemon's event loop; -1 when frames are always ready (replay).
    virtual int pollFd() const { return -1; }
    // The next frame. Returns false at the end of a finite source; throws
    // std::runtime_error naming the source on a failure that ends it.
    virtual bool next(Frame* frame) = 0;
};

}  // namespace keystone::drivers
