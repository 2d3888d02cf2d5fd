// A libcamera camera as a FrameSource. libcamera completes requests on its
// own thread; that thread only queues the finished request and writes an
// eventfd, which the daemon's loop polls like a V4L2 fd. The loop then
// converts the newest frame (NV12, YUV420, YUYV, RGB or grey to BGR, once),
// and gives every buffer back by requeueing its request.
//
// Controls: auto exposure, gain and white balance run for the settle period,
// then are locked at what they reached (AeEnable, ExposureTime,
// AnalogueGain, AwbEnable, ColourGains), the exposure a whole number of
// projector periods; the frame duration is fixed at the configured rate
// (FrameDurationLimits). A camera that libcamera reports removed ends the
// source with DeviceLost, as an unplugged V4L2 device does; so does one
// that delivers nothing for 5 s (an unplug that udev did not report).
// pollFd() is an epoll fd over the eventfd and a one-second timer.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "drivers/camera_controls.hpp"
#include "drivers/frame_source.hpp"

namespace keystone::drivers {

struct LibcameraOptions {
    std::string id;  // libcamera's camera id; empty: the first camera
    int width = 640;
    int height = 480;
    double frameRate = 30;
    // auto (NV12, YUV420, YUYV, then RGB/grey), nv12, yuv420, yuyv
    std::string pixelFormat = "auto";
    int buffers = 4;
    CameraControls controls;
};

class LibcameraSource final : public FrameSource {
public:
    // Starts a CameraManager, acquires and configures the camera and starts
    // it. Throws DeviceLost when there is no such camera (it may appear
    // later), std::runtime_error on other failures, naming the camera.
    explicit LibcameraSource(const LibcameraOptions& options);
    ~LibcameraSource() override;

    std::string describe() const override;
    int pollFd() const override;
    uint64_t generation() const override;
    double frameRate() const override;
    nlohmann::json report() const override;
    // Takes every completed request, converts the newest, requeues all.
    // Returns true with an empty image when none has completed. Throws
    // DeviceLost when the camera was removed.
    bool next(Frame* frame) override;

    int width() const;
    int height() const;

    struct State;

private:
    std::unique_ptr<State> s_;
};

}  // namespace keystone::drivers
