#include "drivers/v4l2_source.hpp"
#include "drivers/v4l2_ioctl.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <sys/mman.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <optional>

#include "drivers/v4l2_controls.hpp"
#include "drivers/v4l2_frames.hpp"

namespace keystone::drivers {

namespace {

std::string fourccName(uint32_t f) {
    std::string s(4, ' ');
    for (int i = 0; i < 4; ++i) s[static_cast<size_t>(i)] = static_cast<char>((f >> (8 * i)) & 0xff);
    return s;
}

double monotonicNow() {
    timespec ts{};
    ::clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

// Openings of any V4L2 device in this process: each source gets the next.
std::atomic<uint64_t> gOpenings{0};

}  // namespace

struct V4l2Source::Mapping {
    void* data = MAP_FAILED;
    size_t length = 0;
    ~Mapping() {
        if (data != MAP_FAILED) ::munmap(data, length);
    }
};

void V4l2Source::fail(const char* what, int err) const {
    const std::string message = std::string("Failed to ") + what + " " + device_ + ": " + std::strerror(err);
    if (err == ENODEV || err == ENOENT || err == ENXIO) throw DeviceLost(message);
    throw std::runtime_error(message);
}

V4l2Source::V4l2Source(const V4l2Options& options) : device_(options.device), generation_(++gOpenings) {
    // Non-blocking: DQBUF answers EAGAIN instead of stalling the loop.
    if (options.fd >= 0) {
        fd_.reset(options.fd);
        const int flags = ::fcntl(fd_.get(), F_GETFL);
        if (flags < 0 || ::fcntl(fd_.get(), F_SETFL, flags | O_NONBLOCK) < 0) fail("set O_NONBLOCK on", errno);
    } else {
        fd_.reset(::open(device_.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
        if (!fd_) fail("open", errno);
    }
    v4l2_capability cap{};
    if (xioctl(fd_.get(), VIDIOC_QUERYCAP, &cap) < 0) {
        if (errno == ENOTTY) throw std::runtime_error(device_ + ": not a V4L2 device (VIDIOC_QUERYCAP: ENOTTY)");
        fail("query capabilities of", errno);
    }
    const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) throw std::runtime_error(device_ + ": not a video capture device");
    if (!(caps & V4L2_CAP_STREAMING)) throw std::runtime_error(device_ + ": does not support streaming I/O");
    negotiate(options);
    settings_ = std::make_unique<V4l2CameraSettings>(fd_.get(), device_, options.controls);
    settings_->apply(frameRate_ > 0 ? 1.0 / frameRate_ : 0);
    startStreaming(std::max(2, options.buffers));
}

void V4l2Source::negotiate(const V4l2Options& options) {
    const std::vector<uint32_t> wanted = v4l2Formats(options.pixelFormat);
    uint32_t width = static_cast<uint32_t>(options.width), height = static_cast<uint32_t>(options.height);
    if (width == 0 || height == 0) {
        v4l2_format now{};
        now.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        if (xioctl(fd_.get(), VIDIOC_G_FMT, &now) < 0) fail("get the format of", errno);
        width = now.fmt.pix.width;
        height = now.fmt.pix.height;
    }
    for (const uint32_t f : wanted) {
        v4l2_format fmt{};
        fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        fmt.fmt.pix.width = width;
        fmt.fmt.pix.height = height;
        fmt.fmt.pix.pixelformat = f;
        fmt.fmt.pix.field = V4L2_FIELD_NONE;
        if (xioctl(fd_.get(), VIDIOC_S_FMT, &fmt) < 0) fail("set the format of", errno);
        // The driver answers with the nearest format it has.
        if (fmt.fmt.pix.pixelformat != f) continue;
        fourcc_ = f;
        width_ = static_cast<int>(fmt.fmt.pix.width);
        height_ = static_cast<int>(fmt.fmt.pix.height);
        bytesPerLine_ = std::max(static_cast<int>(fmt.fmt.pix.bytesperline), minBytesPerLine(f, width_));
        break;
    }
    if (fourcc_ == 0)
        throw std::runtime_error(device_ + ": offers none of YUYV, NV12, GREY, MJPEG (pixel_format " +
                                 options.pixelFormat + ")");
    requestRate(options.frameRate);
}

bool V4l2Source::requestRate(double rate) {
    // The rate is a wish: the driver picks the nearest it has, and one
    // without S_PARM keeps its own. What it set is read back, because that
    // is the rate frames arrive at and recordings are labelled with.
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    bool taken = false;
    if (rate > 0 && xioctl(fd_.get(), VIDIOC_G_PARM, &parm) == 0 &&
        (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
        parm.parm.capture.timeperframe.numerator = 1000;
        parm.parm.capture.timeperframe.denominator = static_cast<uint32_t>(std::lround(rate * 1000));
        taken = xioctl(fd_.get(), VIDIOC_S_PARM, &parm) == 0;
        // EBUSY while streaming: a restart applies it. Only a vanished
        // device is an error here.
        if (!taken && errno == ENODEV) fail("set the frame rate of", errno);
    }
    v4l2_streamparm now{};
    now.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_.get(), VIDIOC_G_PARM, &now) == 0 && now.parm.capture.timeperframe.numerator > 0)
        frameRate_ = static_cast<double>(now.parm.capture.timeperframe.denominator) /
                     static_cast<double>(now.parm.capture.timeperframe.numerator);
    return taken;
}

bool V4l2Source::setFrameRate(double rate) { return requestRate(rate); }

nlohmann::json V4l2Source::report() const {
    nlohmann::json j = settings_ ? settings_->report() : nlohmann::json::object();
    j["format"] = v4l2FormatName(fourcc_);
    j["frame_rate"] = frameRate_;
    j["timestamps"] = driverTimestamps_ ? "driver" : "receipt";
    j["skipped_buffers"] = skipped_;
    j["generation"] = generation_;
    return j;
}

void V4l2Source::startStreaming(int count) {
    v4l2_requestbuffers req{};
    req.count = static_cast<uint32_t>(count);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd_.get(), VIDIOC_REQBUFS, &req) < 0) fail("request buffers from", errno);
    if (req.count < 2) throw std::runtime_error(device_ + ": driver gave fewer than 2 buffers");
    for (uint32_t i = 0; i < req.count; ++i) {
        v4l2_buffer buf{};
        buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        buf.memory = V4L2_MEMORY_MMAP;
        buf.index = i;
        if (xioctl(fd_.get(), VIDIOC_QUERYBUF, &buf) < 0) fail("query a buffer of", errno);
        auto m = std::make_unique<Mapping>();
        m->length = buf.length;
        m->data = ::mmap(nullptr, buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_.get(), buf.m.offset);
        if (m->data == MAP_FAILED) fail("map a buffer of", errno);
        buffers_.push_back(std::move(m));
        if (xioctl(fd_.get(), VIDIOC_QBUF, &buf) < 0) fail("queue a buffer on", errno);
    }
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_.get(), VIDIOC_STREAMON, &type) < 0) fail("start streaming on", errno);
    streaming_ = true;
}

V4l2Source::~V4l2Source() {
    if (streaming_) {
        v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        xioctl(fd_.get(), VIDIOC_STREAMOFF, &type);
    }
    // Unmap before the fd closes (member order does the rest).
    buffers_.clear();
}

std::string V4l2Source::describe() const {
    return "v4l2 " + device_ + " " + std::to_string(width_) + "x" + std::to_string(height_) + " " + fourccName(fourcc_);
}

bool V4l2Source::next(Frame* frame) {
    frame->image.release();
    std::optional<v4l2_buffer> newest;
    for (;;) {
        v4l2_buffer buf{};
        buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        buf.memory = V4L2_MEMORY_MMAP;
        if (xioctl(fd_.get(), VIDIOC_DQBUF, &buf) < 0) {
            if (errno == EAGAIN) break;
            fail("dequeue a buffer from", errno);
        }
        if (newest) {
            ++dropped_;
            if (xioctl(fd_.get(), VIDIOC_QBUF, &*newest) < 0) fail("queue a buffer on", errno);
        }
        newest = buf;
    }
    if (!newest) return true;
    const double received = monotonicNow();
    const Mapping& m = *buffers_.at(newest->index);
    BufferResult result = BufferResult::Short;
    if (!(newest->flags & V4L2_BUF_FLAG_ERROR))
        result = convertBuffer(fourcc_, static_cast<const uint8_t*>(m.data), newest->bytesused, m.length, width_,
                               height_, bytesPerLine_, &frame->image);
    // The capture time, read before QBUF rewrites the struct.
    const double stamp = v4l2BufferSeconds(newest->flags, newest->timestamp.tv_sec, newest->timestamp.tv_usec,
                                           received, &driverTimestamps_);
    // Whatever became of it, the conversion copied the pixels out (or
    // there were none): the buffer goes back before anything can fail.
    if (xioctl(fd_.get(), VIDIOC_QBUF, &*newest) < 0) fail("queue a buffer on", errno);
    if (result != BufferResult::Converted) {
        // An empty, torn or undecodable buffer: skipped, counted, and the
        // stream goes on.
        ++skipped_;
        frame->image.release();
        return true;
    }
    frame->sequence = sequence_++;
    frame->timestamp = stamp;
    if (settings_) settings_->onFrame(frame->timestamp, frameRate_ > 0 ? 1.0 / frameRate_ : 0);
    return true;
}

std::vector<std::string> listVideoDevices() {
    std::vector<std::string> out;
    std::error_code ec;
    for (const auto& entry : std::filesystem::directory_iterator("/dev", ec)) {
        const std::string name = entry.path().filename().string();
        if (name.rfind("video", 0) == 0) out.push_back(entry.path().string());
    }
    std::sort(out.begin(), out.end());
    return out;
}

}  // namespace keystone::drivers
