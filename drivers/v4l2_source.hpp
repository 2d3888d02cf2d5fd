// A V4L2 capture device as a FrameSource: mmap streaming (REQBUFS, QBUF,
// DQBUF, STREAMON), YUYV, NV12, GREY or MJPEG converted to BGR with OpenCV,
// frames stamped with the driver's capture time, camera controls from the
// configuration. The device fd is non-blocking and pollable; the daemon
// reads a frame when it becomes readable.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivers/camera_controls.hpp"
#include "drivers/frame_source.hpp"
#include "drivers/unique_fd.hpp"

namespace keystone::drivers {

struct V4l2Options {
    std::string device = "/dev/video0";
    // An open descriptor of the device to use instead of opening `device`
    // (which then only names it): the source takes it over and closes it.
    // A client's capture device reaches the daemon this way.
    int fd = -1;
    // 0 x 0: the size the device is set to now (an HDMI input's, which its
    // timings decide).
    int width = 640;
    int height = 480;
    double frameRate = 30;
    // auto (YUYV, NV12, GREY, else MJPEG), yuyv, nv12, grey, mjpeg
    std::string pixelFormat = "auto";
    int buffers = 4;
    CameraControls controls;
};

class V4l2CameraSettings;

class V4l2Source final : public FrameSource {
public:
    // Opens and starts streaming. Throws std::runtime_error (DeviceLost when
    // the device node is missing) naming the device and strerror, e.g.
    // "Failed to open /dev/video0: No such file or directory".
    explicit V4l2Source(const V4l2Options& options);
    ~V4l2Source() override;

    std::string describe() const override;
    int pollFd() const override { return fd_.get(); }
    // Takes every buffer the driver has filled, converts only the newest and
    // gives the older ones straight back: a late frame is dropped, not
    // queued. On a spurious wake-up (nothing filled) it returns true with an
    // empty image. Throws DeviceLost on ENODEV, std::runtime_error otherwise.
    bool next(Frame* frame) override;

    int width() const { return width_; }
    int height() const { return height_; }
    // Frames the driver had filled that were dropped for a newer one.
    uint64_t dropped() const { return dropped_; }
    // Buffers the driver filled that gave no frame (empty, torn or an
    // undecodable JPEG); each was given back to the driver and skipped.
    uint64_t skipped() const { return skipped_; }

    // The rate the driver runs at, read back with VIDIOC_G_PARM after
    // asking for one (0 when the driver does not say).
    double frameRate() const override { return frameRate_; }
    // Asks for a new rate while streaming. True when the driver took it
    // (frameRate() is then what it set); false when it cannot change
    // while streaming (EBUSY) or has no rate to set: a restart applies it.
    bool setFrameRate(double rate);
    uint64_t generation() const override { return generation_; }
    nlohmann::json report() const override;

private:
    struct Mapping;
    void negotiate(const V4l2Options& options);
    bool requestRate(double rate);
    void startStreaming(int count);
    [[noreturn]] void fail(const char* what, int err) const;

    std::string device_;
    UniqueFd fd_;
    std::vector<std::unique_ptr<Mapping>> buffers_;
    uint32_t fourcc_ = 0;
    int width_ = 0;
    int height_ = 0;
    int bytesPerLine_ = 0;
    bool streaming_ = false;
    uint64_t sequence_ = 0;
    uint64_t dropped_ = 0;
    uint64_t skipped_ = 0;
    uint64_t generation_ = 0;
    double frameRate_ = 0;
    bool driverTimestamps_ = false;
    std::unique_ptr<V4l2CameraSettings> settings_;
};

// The /dev/video* nodes present, sorted; empty when there are none.
std::vector<std::string> listVideoDevices();

}  // namespace keystone::drivers
