#include "drivers/v4l2_dmabuf.hpp"

#if defined(KEYSTONE_HAVE_V4L2) && defined(KEYSTONE_HAVE_KMS) && defined(KEYSTONE_HAVE_GBM)

#include <fcntl.h>
#include <gbm.h>
#include <linux/dma-buf.h>
#include <linux/videodev2.h>
#include <sys/mman.h>
#include <xf86drm.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <stdexcept>
#include <vector>

#include "drivers/frame_source.hpp"
#include "drivers/unique_fd.hpp"
#include "drivers/v4l2_frames.hpp"
#include "drivers/v4l2_ioctl.hpp"

namespace keystone::drivers {

namespace {

std::string fourccText(uint32_t f) {
    std::string s(4, ' ');
    for (int i = 0; i < 4; ++i) s[static_cast<size_t>(i)] = static_cast<char>((f >> (8 * i)) & 0xff);
    return s;
}

std::string errnoText(int err) { return std::strerror(err); }

double monotonicNow() {
    timespec ts{};
    ::clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

// The rows of bytes a format's image takes (NV12: the chroma plane's half
// rows below the luma).
int imageRows(uint32_t fourcc, int height) { return fourcc == V4L2_PIX_FMT_NV12 ? height + (height + 1) / 2 : height; }

// The GPU's device and its GBM allocator; buffers hold it, so it outlives
// them.
struct Gpu {
    UniqueFd fd;
    std::string driver;
    gbm_device* gbm = nullptr;
    ~Gpu() {
        if (gbm) gbm_device_destroy(gbm);
    }
};

// The memory of one capture buffer: a dma-buf (a GBM bo's or the capture
// driver's export) that the renderer samples and the CPU can map.
struct Memory {
    std::shared_ptr<Gpu> gpu;
    gbm_bo* bo = nullptr;
    UniqueFd fd;
    size_t length = 0;
    ~Memory() {
        fd.reset();
        if (bo) gbm_bo_destroy(bo);
    }
};

// The frame as BGR, read through a CPU mapping of the dma-buf (bracketed by
// DMA_BUF_IOCTL_SYNC, so caches agree with what the device wrote).
cv::Mat mapAndConvert(const Memory& m, uint32_t fourcc, size_t bytesUsed, int width, int height, int bytesPerLine) {
    void* data = ::mmap(nullptr, m.length, PROT_READ, MAP_SHARED, m.fd.get(), 0);
    if (data == MAP_FAILED) return {};
    dma_buf_sync sync{};
    sync.flags = DMA_BUF_SYNC_START | DMA_BUF_SYNC_READ;
    xioctl(m.fd.get(), DMA_BUF_IOCTL_SYNC, &sync);
    cv::Mat out;
    convertBuffer(fourcc, static_cast<const uint8_t*>(data), bytesUsed, m.length, width, height, bytesPerLine, &out);
    sync.flags = DMA_BUF_SYNC_END | DMA_BUF_SYNC_READ;
    xioctl(m.fd.get(), DMA_BUF_IOCTL_SYNC, &sync);
    ::munmap(data, m.length);
    return out;
}

}  // namespace

// The device and its queue. Only the stream owns it: a buffer still held
// when the stream has gone is not queued again (its memory lives on in the
// buffer), and the device closes with the stream.
struct V4l2DmaBufStream::State {
    std::string device;
    UniqueFd fd;
    uint32_t memoryType = V4L2_MEMORY_MMAP;
    uint32_t fourcc = 0;
    int width = 0, height = 0, bytesPerLine = 0;
    bool streaming = false;
    std::vector<std::shared_ptr<Memory>> memory;

    ~State() {
        // The exports first: vb2 keeps a buffer that a dma-buf still
        // references, and would refuse the next path its buffers.
        memory.clear();
        if (!fd) return;
        v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        if (streaming) xioctl(fd.get(), VIDIOC_STREAMOFF, &type);
        v4l2_requestbuffers none{};
        none.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        none.memory = memoryType;
        xioctl(fd.get(), VIDIOC_REQBUFS, &none);
    }

    [[noreturn]] void fail(const std::string& what, int err) const {
        const std::string message = "Failed to " + what + " " + device + ": " + errnoText(err);
        if (err == ENODEV || err == ENXIO) throw DeviceLost(message);
        throw std::runtime_error(message);
    }

    int queue(uint32_t index) {
        v4l2_buffer b{};
        b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        b.memory = memoryType;
        b.index = index;
        if (memoryType == V4L2_MEMORY_DMABUF) {
            b.m.fd = memory.at(index)->fd.get();
            b.length = static_cast<uint32_t>(memory.at(index)->length);
        }
        return xioctl(fd.get(), VIDIOC_QBUF, &b) < 0 ? errno : 0;
    }
};

namespace {

// The formats both the CPU fallback and the GPU read, the device's own
// first; S_FMT at the device's size. Returns the format set, or why none.
std::string setFormat(V4l2DmaBufStream::State& s, const ContentGpu& gpu, int bytesPerLine) {
    v4l2_format now{};
    now.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(s.fd.get(), VIDIOC_G_FMT, &now) < 0) s.fail("get the format of", errno);
    const std::vector<uint32_t> formats =
        dmaBufCaptureFormats(gpu, now.fmt.pix.pixelformat, v4l2Formats("auto"));
    for (const uint32_t f : formats) {
        v4l2_format fmt{};
        fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        fmt.fmt.pix.width = now.fmt.pix.width;
        fmt.fmt.pix.height = now.fmt.pix.height;
        fmt.fmt.pix.pixelformat = f;
        fmt.fmt.pix.field = V4L2_FIELD_NONE;
        fmt.fmt.pix.bytesperline = static_cast<uint32_t>(bytesPerLine);
        if (xioctl(s.fd.get(), VIDIOC_S_FMT, &fmt) < 0) s.fail("set the format of", errno);
        if (fmt.fmt.pix.pixelformat != f) continue;
        s.fourcc = f;
        s.width = static_cast<int>(fmt.fmt.pix.width);
        s.height = static_cast<int>(fmt.fmt.pix.height);
        s.bytesPerLine = static_cast<int>(fmt.fmt.pix.bytesperline);
        return {};
    }
    return "the device offers no format the GPU imports (it sends " + fourccText(now.fmt.pix.pixelformat) + ")";
}

std::shared_ptr<Gpu> openGpu(const ContentGpu& target) {
    auto gpu = std::make_shared<Gpu>();
    gpu->fd.reset(::open(target.node.c_str(), O_RDWR | O_CLOEXEC));
    if (!gpu->fd) throw std::runtime_error("Failed to open " + target.node + ": " + errnoText(errno));
    if (drmVersionPtr v = drmGetVersion(gpu->fd.get())) {
        gpu->driver = v->name;
        drmFreeVersion(v);
    } else {
        gpu->driver = target.node;
    }
    return gpu;
}

std::string capDriver(int fd, const std::string& device) {
    v4l2_capability cap{};
    if (xioctl(fd, VIDIOC_QUERYCAP, &cap) < 0) return device;
    return reinterpret_cast<const char*>(cap.driver);
}

// Exported: the driver's MMAP buffers, each exported; the GPU must take the
// first (PRIME import), as its EGL driver would.
std::string setUpExported(V4l2DmaBufStream::State& s, const ContentGpu& target, int count) {
    if (std::string why = setFormat(s, target, 0); !why.empty()) return why;
    const std::shared_ptr<Gpu> gpu = openGpu(target);
    v4l2_requestbuffers req{};
    req.count = static_cast<uint32_t>(count);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (xioctl(s.fd.get(), VIDIOC_REQBUFS, &req) < 0) s.fail("request buffers from", errno);
    s.memoryType = V4L2_MEMORY_MMAP;
    if (req.count < 2) return "the driver gave fewer than 2 buffers";
    for (uint32_t i = 0; i < req.count; ++i) {
        v4l2_exportbuffer e{};
        e.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        e.index = i;
        e.flags = O_RDONLY | O_CLOEXEC;
        if (xioctl(s.fd.get(), VIDIOC_EXPBUF, &e) < 0)
            return capDriver(s.fd.get(), s.device) + " exports no dma-buf (VIDIOC_EXPBUF: " + errnoText(errno) + ")";
        auto m = std::make_shared<Memory>();
        m->fd.reset(e.fd);
        m->length = static_cast<size_t>(::lseek(e.fd, 0, SEEK_END));
        if (i == 0) {
            uint32_t handle = 0;
            if (drmPrimeFDToHandle(gpu->fd.get(), e.fd, &handle) < 0)
                return gpu->driver + " refused the dma-buf " + capDriver(s.fd.get(), s.device) +
                       " exported (PRIME import: " + errnoText(errno) + ")";
            drm_gem_close close{};
            close.handle = handle;
            drmIoctl(gpu->fd.get(), DRM_IOCTL_GEM_CLOSE, &close);
        }
        s.memory.push_back(std::move(m));
    }
    return {};
}

// GpuBuffers: linear GBM bos of the GPU, queued as DMABUF at their stride.
std::string setUpGpuBuffers(V4l2DmaBufStream::State& s, const ContentGpu& target, int count) {
    if (std::string why = setFormat(s, target, 0); !why.empty()) return why;
    const std::shared_ptr<Gpu> gpu = openGpu(target);
    gpu->gbm = gbm_create_device(gpu->fd.get());
    if (!gpu->gbm) return "no GBM device on " + target.node;
    // A row of the image as 32-bit texels: the GPU allocates bytes, the
    // renderer later reads them as the capture format.
    const int rowBytes = minBytesPerLine(s.fourcc, s.width);
    const uint32_t texels = static_cast<uint32_t>((rowBytes + 3) / 4);
    const uint32_t rows = static_cast<uint32_t>(imageRows(s.fourcc, s.height));
    std::vector<std::shared_ptr<Memory>> memory;
    for (int i = 0; i < count; ++i) {
        auto m = std::make_shared<Memory>();
        m->gpu = gpu;
        m->bo = gbm_bo_create(gpu->gbm, texels, rows, GBM_FORMAT_XRGB8888, GBM_BO_USE_LINEAR | GBM_BO_USE_RENDERING);
        if (!m->bo)
            return gpu->driver + " cannot allocate a linear " + std::to_string(texels) + "x" + std::to_string(rows) +
                   " buffer (gbm_bo_create: " + errnoText(errno) + ")";
        m->fd.reset(gbm_bo_get_fd(m->bo));
        if (!m->fd) return gpu->driver + " cannot export its buffer (gbm_bo_get_fd: " + errnoText(errno) + ")";
        m->length = static_cast<size_t>(gbm_bo_get_stride(m->bo)) * rows;
        memory.push_back(std::move(m));
    }
    // The GPU's stride becomes the capture's bytesperline; a driver that
    // will not write at that stride cannot fill these buffers.
    const int stride = static_cast<int>(gbm_bo_get_stride(memory.front()->bo));
    if (std::string why = setFormat(s, target, stride); !why.empty()) return why;
    if (s.bytesPerLine != stride)
        return capDriver(s.fd.get(), s.device) + " writes lines of " + std::to_string(s.bytesPerLine) +
               " bytes, the GPU's buffers have a stride of " + std::to_string(stride);
    v4l2_requestbuffers req{};
    req.count = static_cast<uint32_t>(count);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_DMABUF;
    if (xioctl(s.fd.get(), VIDIOC_REQBUFS, &req) < 0) {
        if (errno == ENODEV) s.fail("request buffers from", errno);
        return capDriver(s.fd.get(), s.device) + " takes no dma-buf buffers (VIDIOC_REQBUFS V4L2_MEMORY_DMABUF: " +
               errnoText(errno) + ")";
    }
    s.memoryType = V4L2_MEMORY_DMABUF;
    if (req.count < 2) return "the driver gave fewer than 2 buffers";
    memory.resize(std::min<size_t>(memory.size(), req.count));
    s.memory = std::move(memory);
    return {};
}

}  // namespace

V4l2DmaBufStream::V4l2DmaBufStream(int fd, const std::string& device, CapturePath path, const ContentGpu& gpu,
                                   int buffers)
    : path_(path), state_(std::make_shared<State>()), feedback_(std::make_shared<CaptureFeedback>()) {
    State& s = *state_;
    s.device = device;
    s.fd.reset(::fcntl(fd, F_DUPFD_CLOEXEC, 0));
    if (!s.fd) s.fail("duplicate the descriptor of", errno);
    // Non-blocking (the flag belongs to the open file, shared with `fd`):
    // DQBUF answers EAGAIN instead of stalling the loop.
    const int flags = ::fcntl(s.fd.get(), F_GETFL);
    if (flags < 0 || ::fcntl(s.fd.get(), F_SETFL, flags | O_NONBLOCK) < 0) s.fail("set O_NONBLOCK on", errno);
    if (path == CapturePath::Copy) throw std::invalid_argument("V4l2DmaBufStream: the copy is V4l2Source's");
    const std::string why = path == CapturePath::Exported ? setUpExported(s, gpu, buffers)
                                                          : setUpGpuBuffers(s, gpu, buffers);
    if (!why.empty()) throw std::runtime_error(why);
    for (uint32_t i = 0; i < s.memory.size(); ++i) {
        if (const int err = s.queue(i)) {
            if (err == ENODEV) s.fail("queue a buffer on", err);
            throw std::runtime_error(capDriver(s.fd.get(), device) + " refused a dma-buf buffer (VIDIOC_QBUF: " +
                                     errnoText(err) + ")");
        }
    }
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(s.fd.get(), VIDIOC_STREAMON, &type) < 0) {
        if (errno == ENODEV) s.fail("start streaming on", errno);
        throw std::runtime_error(capDriver(s.fd.get(), device) + " does not stream into these buffers (VIDIOC_STREAMON: " +
                                 errnoText(errno) + ")");
    }
    s.streaming = true;
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(s.fd.get(), VIDIOC_G_PARM, &parm) == 0 && parm.parm.capture.timeperframe.numerator > 0)
        frameRate_ = static_cast<double>(parm.parm.capture.timeperframe.denominator) /
                     static_cast<double>(parm.parm.capture.timeperframe.numerator);
}

V4l2DmaBufStream::~V4l2DmaBufStream() = default;

int V4l2DmaBufStream::pollFd() const { return state_->fd.get(); }

std::string V4l2DmaBufStream::describe() const {
    const State& s = *state_;
    return "v4l2 " + s.device + " " + std::to_string(s.width) + "x" + std::to_string(s.height) + " " +
           fourccText(s.fourcc);
}

std::shared_ptr<const CapturedBuffer> V4l2DmaBufStream::next() {
    State& s = *state_;
    bool have = false;
    v4l2_buffer newest{};
    for (;;) {
        v4l2_buffer b{};
        b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        b.memory = s.memoryType;
        if (xioctl(s.fd.get(), VIDIOC_DQBUF, &b) < 0) {
            if (errno == EAGAIN) break;
            s.fail("dequeue a buffer from", errno);
        }
        if (have)
            if (const int err = s.queue(newest.index)) s.fail("queue a buffer on", err);
        newest = b;
        have = true;
    }
    if (!have) return nullptr;
    if (newest.flags & V4L2_BUF_FLAG_ERROR) {
        if (const int err = s.queue(newest.index)) s.fail("queue a buffer on", err);
        return nullptr;
    }
    const std::shared_ptr<Memory> memory = s.memory.at(newest.index);
    auto* buffer = new CapturedBuffer;
    gl::DmaBufFrame& f = buffer->frame;
    f.width = s.width;
    f.height = s.height;
    f.fourcc = drmFourccOfV4l2(s.fourcc);
    f.modifier = gl::kDrmFormatModLinear;
    f.planes[0] = {memory->fd.get(), 0, static_cast<uint32_t>(s.bytesPerLine)};
    f.planeCount = 1;
    if (s.fourcc == V4L2_PIX_FMT_NV12) {
        f.planes[1] = {memory->fd.get(), static_cast<uint32_t>(s.bytesPerLine * s.height),
                       static_cast<uint32_t>(s.bytesPerLine)};
        f.planeCount = 2;
    }
    buffer->sequence = sequence_++;
    bool fromDriver = false;
    buffer->timestamp = v4l2BufferSeconds(newest.flags, newest.timestamp.tv_sec, newest.timestamp.tv_usec,
                                          monotonicNow(), &fromDriver);
    buffer->feedback = feedback_;
    buffer->memory = memory;
    const uint32_t fourcc = s.fourcc;
    const int width = s.width, height = s.height, bpl = s.bytesPerLine;
    const size_t used = newest.bytesused;
    const Memory* raw = memory.get();
    buffer->pixels = [raw, fourcc, used, width, height, bpl] {
        return mapAndConvert(*raw, fourcc, used, width, height, bpl);
    };
    // Back to the driver when the last holder lets go, if the stream is
    // still there.
    const std::weak_ptr<State> weak = state_;
    const uint32_t index = newest.index;
    return std::shared_ptr<const CapturedBuffer>(buffer, [weak, index](const CapturedBuffer* b) {
        delete b;
        if (const std::shared_ptr<State> state = weak.lock(); state && state->streaming) state->queue(index);
    });
}

}  // namespace keystone::drivers

#endif
