// A content frame in dma-buf memory, as its exporter describes it: what a
// producer (a V4L2 capture, a GBM buffer) hands the renderer to sample in
// place (gl/dmabuf_image.hpp imports it). Plain data, so that layers built
// without EGL can pass frames along.
#pragma once

#include <array>
#include <cstdint>

namespace keystone::gl {

// DRM format modifiers (values from the kernel's drm_fourcc.h, which this
// layer does not otherwise need).
inline constexpr std::uint64_t kDrmFormatModLinear = 0;
inline constexpr std::uint64_t kDrmFormatModInvalid = 0x00ffffffffffffffULL;

// One plane of a frame in dma-buf memory. The fd is borrowed: the caller
// keeps it and may close it after the call (an imported buffer stays alive
// through the import, see DmaBufImages).
struct DmaBufPlane {
    int fd = -1;
    std::uint32_t offset = 0;  // bytes from the start of the buffer
    std::uint32_t stride = 0;  // bytes from one row to the next (pitch)
};

// A content frame in dma-buf memory, described as the exporter describes
// it. Single-plane RGB formats (DRM_FORMAT_XRGB8888, ARGB8888, XBGR8888,
// ...) are sampled as their colours whatever the byte order; YUV formats
// (NV12, YUYV, ...) where the driver offers them, converted by the driver
// (EGL's default: BT.601, narrow range). Alpha is ignored.
struct DmaBufFrame {
    int width = 0, height = 0;
    std::uint32_t fourcc = 0;  // DRM_FORMAT_* (the same codes as GBM_FORMAT_*)
    // The buffer's layout (DRM_FORMAT_MOD_*); kDrmFormatModInvalid means
    // "implicit": the exporter and the driver agree without being told,
    // which is all a display without EGL_EXT_image_dma_buf_import_modifiers
    // can take.
    std::uint64_t modifier = kDrmFormatModInvalid;
    std::array<DmaBufPlane, 4> planes{};
    int planeCount = 1;
    // The caller's name for this buffer, constant while it holds the same
    // memory (the index into a capture ring, say); 0: the buffer is
    // recognised by the inodes of its planes' fds instead, which is the
    // same for every fd of one dma-buf whatever its number.
    std::uint64_t bufferId = 0;
};

}  // namespace keystone::gl
