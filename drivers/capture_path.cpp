#include "drivers/capture_path.hpp"

#include <linux/videodev2.h>

#include <algorithm>

namespace keystone::drivers {

namespace {

constexpr uint32_t drmFourcc(char a, char b, char c, char d) {
    return static_cast<uint32_t>(a) | (static_cast<uint32_t>(b) << 8) | (static_cast<uint32_t>(c) << 16) |
           (static_cast<uint32_t>(d) << 24);
}

}  // namespace

std::string_view toString(CapturePath path) {
    switch (path) {
        case CapturePath::Exported: return "exported-dmabuf";
        case CapturePath::GpuBuffers: return "gpu-dmabuf";
        case CapturePath::Copy: break;
    }
    return "copy";
}

bool ContentGpu::imports(uint32_t drmFourcc) const {
    if (node.empty() || drmFourcc == 0) return false;
    return !formatsKnown || std::find(fourccs.begin(), fourccs.end(), drmFourcc) != fourccs.end();
}

CapturePathChoice chooseCapturePath(const ContentGpu& gpu, const std::function<std::string(CapturePath)>& tryPath) {
    CapturePathChoice c;
    if (gpu.node.empty()) {
        c.exportedRefused = c.gpuRefused = gpu.absent.empty() ? "no GPU to share buffers with" : gpu.absent;
        return c;
    }
    c.exportedRefused = tryPath(CapturePath::Exported);
    if (c.exportedRefused.empty()) {
        c.path = CapturePath::Exported;
        return c;
    }
    c.gpuRefused = tryPath(CapturePath::GpuBuffers);
    if (c.gpuRefused.empty()) c.path = CapturePath::GpuBuffers;
    return c;
}

uint32_t drmFourccOfV4l2(uint32_t v4l2Fourcc) {
    // V4L2 names RGB formats by their bytes in memory, DRM by the bits of a
    // little-endian word: V4L2's XR24 (B, G, R, X) is DRM's XRGB8888.
    switch (v4l2Fourcc) {
        case V4L2_PIX_FMT_YUYV: return drmFourcc('Y', 'U', 'Y', 'V');
        case V4L2_PIX_FMT_UYVY: return drmFourcc('U', 'Y', 'V', 'Y');
        case V4L2_PIX_FMT_NV12: return drmFourcc('N', 'V', '1', '2');
        case V4L2_PIX_FMT_XBGR32: return drmFourcc('X', 'R', '2', '4');
        case V4L2_PIX_FMT_ABGR32: return drmFourcc('A', 'R', '2', '4');
        case V4L2_PIX_FMT_XRGB32: return drmFourcc('B', 'X', '2', '4');
        case V4L2_PIX_FMT_ARGB32: return drmFourcc('B', 'A', '2', '4');
        default: return 0;
    }
}

std::vector<uint32_t> dmaBufCaptureFormats(const ContentGpu& gpu, uint32_t current,
                                           const std::vector<uint32_t>& readable) {
    std::vector<uint32_t> order;
    if (std::find(readable.begin(), readable.end(), current) != readable.end()) order.push_back(current);
    for (const uint32_t f : readable)
        if (f != current) order.push_back(f);
    std::vector<uint32_t> out;
    for (const uint32_t f : order)
        if (gpu.imports(drmFourccOfV4l2(f))) out.push_back(f);
    return out;
}

}  // namespace keystone::drivers
