// Live content from a V4L2 capture device (an HDMI-to-CSI bridge, a USB
// HDMI grabber): whatever another machine outputs becomes the content that
// keystoned corrects. The device is the client's: keystonectl opens it with
// the caller's rights and passes the descriptor (SCM_RIGHTS), so the daemon
// reads no device its clients could not.
//
// Frames are read on the daemon's loop when the device's fd is readable
// (non-blocking DQBUF; the newest filled buffer is taken, older ones go
// straight back), converted to BGR and fitted to the content size: one copy
// per captured frame, which the renderer then uploads.
//
// A device that goes away (unplugged, its driver unbound: ENODEV or a
// hang-up) is dropped at once, so that its driver can be removed; the last
// frame stays on the projector and `lost()` says why until other content is
// chosen. The descriptor is the client's, so it is not opened again here.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>

#include "drivers/frame_source.hpp"

namespace keystone::daemon {

class CaptureInput {
public:
    // Starts streaming from the device on `fd` (taken over; closed by this
    // object), `name` being the client's name for it, or from the device at
    // `name` when `fd` is -1. Blocks (format negotiation, STREAMON): the
    // daemon calls it on its worker. Throws std::runtime_error naming the
    // device and the reason ("... not a V4L2 device ...").
    CaptureInput(int fd, const std::string& name, cv::Size contentSize);
    ~CaptureInput();
    CaptureInput(const CaptureInput&) = delete;
    CaptureInput& operator=(const CaptureInput&) = delete;

    // The descriptor the loop watches; -1 once the device is lost.
    int pollFd() const;
    // The device is readable (or hung up): takes the newest frame. Returns
    // false when the device is gone; the caller stops watching pollFd(),
    // then calls release().
    bool onReadable(uint32_t revents);
    // Closes the lost device (after the loop stopped watching its fd).
    void release();

    // The newest frame at the content size (black until the first one); a
    // new frame is a new cv::Mat, so its data pointer tells a change.
    const cv::Mat& frame() const { return frame_; }
    const std::string& lost() const { return lost_; }
    // {"device", "frames", "frame_rate", "lost"} for status.
    nlohmann::json status() const;

private:
    std::unique_ptr<drivers::FrameSource> source_;
    std::string name_;
    std::string description_;
    cv::Size size_;
    cv::Mat frame_;
    uint64_t frames_ = 0;
    std::string lost_;
};

}  // namespace keystone::daemon
