// How live capture content (daemon/capture_input.hpp) reaches the renderer,
// best first:
//
//   exported-dmabuf  the capture driver's own buffers (MMAP), exported with
//                    VIDIOC_EXPBUF and imported by the display's GPU: no
//                    copy, where the GPU accepts another driver's dma-buf
//                    (contiguous memory on a board's ISP or CSI receiver).
//   gpu-dmabuf       buffers allocated on the display's GPU (GBM, linear),
//                    exported as dma-bufs and queued to the capture device
//                    with V4L2_MEMORY_DMABUF: the driver writes into the
//                    GPU's memory, the renderer samples a buffer of its own
//                    device, no copy. Needs a capture driver that can write
//                    into an imported buffer (vb2-vmalloc maps it, vb2-dma-
//                    contig needs it contiguous).
//   copy             the driver's MMAP buffers converted to BGR on the CPU
//                    and uploaded: always possible.
//
// chooseCapturePath tries them in that order and keeps why each better one
// was refused, for `status`.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "gl/dmabuf_frame.hpp"

namespace keystone::drivers {

enum class CapturePath { Exported, GpuBuffers, Copy };

// "exported-dmabuf", "gpu-dmabuf", "copy".
std::string_view toString(CapturePath path);

// The display's GPU as a capture sees it: where its buffers come from and
// what its renderer imports.
struct ContentGpu {
    // The GPU's device node to allocate on, the display's card
    // ("/dev/dri/card0"): not its render node, where a GPU without render
    // buffers of its own (virtio-gpu under kms_swrast, which allocates dumb
    // buffers) is refused (DRM_IOCTL_MODE_CREATE_DUMB: Permission denied).
    // Empty when there is no GPU to share buffers with, `absent` saying why.
    std::string node;
    std::string absent;
    // The DRM fourccs the renderer imports; unknown (any is tried) when
    // formatsKnown is false.
    bool formatsKnown = false;
    std::vector<uint32_t> fourccs;

    bool imports(uint32_t drmFourcc) const;
};

// The path taken, and why each better one was refused (empty where it was
// taken or not reached).
struct CapturePathChoice {
    CapturePath path = CapturePath::Copy;
    std::string exportedRefused;
    std::string gpuRefused;
};

// Tries the exported path, then the GPU's buffers, through `tryPath`, which
// sets the path up and returns "" when it works, else why it does not; the
// copy is not tried (it is what is left). Without a GPU neither dma-buf path
// is tried and both are refused with gpu.absent.
CapturePathChoice chooseCapturePath(const ContentGpu& gpu, const std::function<std::string(CapturePath)>& tryPath);

// The DRM fourcc of a V4L2 capture format whose bytes a GPU can sample as
// they are (YUYV, UYVY, NV12, the 32-bit RGBs); 0 for any other.
uint32_t drmFourccOfV4l2(uint32_t v4l2Fourcc);

// The V4L2 formats to ask a capture device for on a dma-buf path, best
// first: `current` (the format the device is set to, what its source sends)
// when it is one of `readable`, then the rest of `readable` in order,
// keeping only those the GPU imports. `readable`: the formats the CPU can
// also convert (for a renderer that cannot import after all).
std::vector<uint32_t> dmaBufCaptureFormats(const ContentGpu& gpu, uint32_t current,
                                           const std::vector<uint32_t>& readable);

// Import counts of one capture's frames, which the displays fill in as they
// show them: imported in place, or mapped and copied because the renderer
// refused (`refused` says why; once refused, frames are copied).
struct CaptureFeedback {
    uint64_t imported = 0;
    uint64_t copied = 0;
    std::string refused;
};

// One filled capture buffer in dma-buf memory, as the loop hands it to the
// display. It goes back to the driver when the last holder lets go of it;
// the memory itself stays valid while it is held, even after the device has
// gone (the last frame stays on the projector).
struct CapturedBuffer {
    gl::DmaBufFrame frame;  // fds owned by `memory`
    uint64_t sequence = 0;
    double timestamp = 0;
    // The frame as BGR8 at its own size, mapped and converted on the CPU:
    // the copy, for a renderer that cannot import it. Empty on failure.
    std::function<cv::Mat()> pixels;
    std::shared_ptr<CaptureFeedback> feedback;
    std::shared_ptr<const void> memory;
};

}  // namespace keystone::drivers
