// Live content from a V4L2 capture device (an HDMI-to-CSI bridge, a USB
// HDMI grabber): whatever another machine outputs becomes the content that
// keystoned corrects. The device is the client's: keystonectl opens it with
// the caller's rights and passes the descriptor (SCM_RIGHTS), so the daemon
// reads no device its clients could not.
//
// Frames are read on the daemon's loop when the device's fd is readable
// (non-blocking DQBUF; the newest filled buffer is taken, older ones go
// straight back). How they reach the renderer is the best of three paths
// (drivers/capture_path.hpp) the display's GPU allows: the driver's buffers
// exported as dma-bufs, or the GPU's own buffers queued to the driver, both
// sampled in place by the renderer (buffer() holds the newest); else the
// copy, converted to BGR and fitted to the content size (frame()). status()
// says which path runs and why the better ones were refused.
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

#include "drivers/capture_path.hpp"
#include "drivers/frame_source.hpp"
#if defined(KEYSTONE_HAVE_V4L2) && defined(KEYSTONE_HAVE_KMS) && defined(KEYSTONE_HAVE_GBM)
#define KEYSTONE_HAVE_V4L2_DMABUF 1
#include "drivers/v4l2_dmabuf.hpp"
#endif

namespace keystone::daemon {

class CaptureInput {
public:
    // Starts streaming from the device on `fd` (taken over; closed by this
    // object), `name` being the client's name for it, or from the device at
    // `name` when `fd` is -1, sharing buffers with `gpu` where it can.
    // Blocks (format negotiation, buffer allocation, STREAMON): the daemon
    // calls it on its worker. Throws std::runtime_error naming the device
    // and the reason ("... not a V4L2 device ...").
    CaptureInput(int fd, const std::string& name, cv::Size contentSize, const drivers::ContentGpu& gpu = {});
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
    // new frame is a new cv::Mat, so its data pointer tells a change. On a
    // dma-buf path it stays black: the frames are in buffer().
    const cv::Mat& frame() const { return frame_; }
    // The newest frame in dma-buf memory on a dma-buf path (nullptr until
    // the first, and on the copy path); a new frame is a new buffer.
    const std::shared_ptr<const drivers::CapturedBuffer>& buffer() const { return buffer_; }
    drivers::CapturePath path() const { return choice_.path; }
    const std::string& lost() const { return lost_; }
    // {"device", "frames", "frame_rate", "lost", "path", "zero_copy",
    // "refused", "imported_frames", "copied_frames"} for status.
    nlohmann::json status() const;

private:
    void startCopy(int fd);

    std::unique_ptr<drivers::FrameSource> source_;
#ifdef KEYSTONE_HAVE_V4L2_DMABUF
    std::unique_ptr<drivers::V4l2DmaBufStream> stream_;
#endif
    drivers::CapturePathChoice choice_;
    std::shared_ptr<const drivers::CapturedBuffer> buffer_;
    std::string name_;
    std::string description_;
    cv::Size size_;
    cv::Mat frame_;
    uint64_t frames_ = 0;
    std::string lost_;
};

}  // namespace keystone::daemon
