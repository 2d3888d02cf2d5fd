// A V4L2 capture device streaming into dma-bufs the display's GPU can
// sample in place (the two better paths of drivers/capture_path.hpp):
//
//   Exported    REQBUFS with V4L2_MEMORY_MMAP, each buffer exported with
//               VIDIOC_EXPBUF; refused unless the GPU's device takes
//               the first export (PRIME import), which is what its EGL
//               driver does with it.
//   GpuBuffers  linear GBM buffer objects on the GPU's card node, as many
//               32-bit texels a row as the format's bytes need, exported
//               with gbm_bo_get_fd and queued with V4L2_MEMORY_DMABUF at the
//               GBM stride as bytesperline.
//
// Frames are read as V4l2Source reads them (non-blocking DQBUF on the
// loop, the newest kept, older ones straight back), but the newest is not
// copied: it is handed out as a CapturedBuffer that goes back to the driver
// when its last holder lets go. Only built with V4L2, KMS and GBM.
#pragma once

#include <memory>
#include <string>

#include "drivers/capture_path.hpp"

namespace keystone::drivers {

class V4l2DmaBufStream {
public:
    // Sets the device on `fd` (borrowed: the stream keeps a duplicate) up
    // for `path` (Exported or GpuBuffers) on `gpu` at the size it is set
    // to, and starts streaming. Throws std::runtime_error saying why the
    // path is refused ("virtio_gpu refused the dma-buf vivid exported
    // (PRIME import: No such device)"); the device is then left with no
    // buffers, ready for another path.
    V4l2DmaBufStream(int fd, const std::string& device, CapturePath path, const ContentGpu& gpu, int buffers = 6);
    ~V4l2DmaBufStream();
    V4l2DmaBufStream(const V4l2DmaBufStream&) = delete;
    V4l2DmaBufStream& operator=(const V4l2DmaBufStream&) = delete;

    int pollFd() const;
    // The newest filled buffer, or nullptr when none is (a spurious
    // wake-up, a buffer the driver flagged as bad). Throws DeviceLost on
    // ENODEV, std::runtime_error otherwise.
    std::shared_ptr<const CapturedBuffer> next();

    CapturePath path() const { return path_; }
    // "v4l2 /dev/video2 640x360 YUYV".
    std::string describe() const;
    double frameRate() const { return frameRate_; }
    // The import counts the displays report for this stream's frames.
    const CaptureFeedback& feedback() const { return *feedback_; }

    struct State;

private:
    CapturePath path_;
    std::shared_ptr<State> state_;
    std::shared_ptr<CaptureFeedback> feedback_;
    double frameRate_ = 0;
    uint64_t sequence_ = 0;
};

}  // namespace keystone::drivers
