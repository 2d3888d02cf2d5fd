#include "drivers/v4l2_source.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <optional>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace keystone::drivers {

namespace {

int xioctl(int fd, unsigned long request, void* arg) {
    int r;
    do {
        r = ::ioctl(fd, request, arg);
    } while (r < 0 && errno == EINTR);
    return r;
}

std::string fourccName(uint32_t f) {
    std::string s(4, ' ');
    for (int i = 0; i < 4; ++i) s[static_cast<size_t>(i)] = static_cast<char>((f >> (8 * i)) & 0xff);
    return s;
}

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

V4l2Source::V4l2Source(const V4l2Options& options) : device_(options.device) {
    // Non-blocking: DQBUF answers EAGAIN instead of stalling the loop.
    fd_.reset(::open(device_.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
    if (!fd_) fail("open", errno);
    v4l2_capability cap{};
    if (xioctl(fd_.get(), VIDIOC_QUERYCAP, &cap) < 0) fail("query capabilities of", errno);
    const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) throw std::runtime_error(device_ + ": not a video capture device");
    if (!(caps & V4L2_CAP_STREAMING)) throw std::runtime_error(device_ + ": does not support streaming I/O");
    negotiate(options);
    startStreaming(std::max(2, options.buffers));
}

void V4l2Source::negotiate(const V4l2Options& options) {
    std::vector<uint32_t> wanted;
    if (options.pixelFormat == "yuyv") wanted = {V4L2_PIX_FMT_YUYV};
    else if (options.pixelFormat == "mjpeg") wanted = {V4L2_PIX_FMT_MJPEG};
    // YUYV first: converting it costs far less CPU than decoding JPEG.
    else wanted = {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG};
    for (const uint32_t f : wanted) {
        v4l2_format fmt{};
        fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        fmt.fmt.pix.width = static_cast<uint32_t>(options.width);
        fmt.fmt.pix.height = static_cast<uint32_t>(options.height);
        fmt.fmt.pix.pixelformat = f;
        fmt.fmt.pix.field = V4L2_FIELD_NONE;
        if (xioctl(fd_.get(), VIDIOC_S_FMT, &fmt) < 0) fail("set the format of", errno);
        // The driver answers with the nearest format it has.
        if (fmt.fmt.pix.pixelformat != f) continue;
        fourcc_ = f;
        width_ = static_cast<int>(fmt.fmt.pix.width);
        height_ = static_cast<int>(fmt.fmt.pix.height);
        bytesPerLine_ = static_cast<int>(fmt.fmt.pix.bytesperline);
        if (bytesPerLine_ < width_ * 2) bytesPerLine_ = width_ * 2;
        break;
    }
    if (fourcc_ == 0)
        throw std::runtime_error(device_ + ": offers neither YUYV nor MJPEG (pixel_format " + options.pixelFormat + ")");

    // The frame rate is a wish: drivers without S_PARM keep their own.
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (options.frameRate > 0) {
        parm.parm.capture.timeperframe.numerator = 1000;
        parm.parm.capture.timeperframe.denominator = static_cast<uint32_t>(std::lround(options.frameRate * 1000));
        xioctl(fd_.get(), VIDIOC_S_PARM, &parm);
    }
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
    const Mapping& m = *buffers_.at(newest->index);
    const bool corrupt = (newest->flags & V4L2_BUF_FLAG_ERROR) != 0;
    if (!corrupt) {
        if (fourcc_ == V4L2_PIX_FMT_YUYV) {
            const size_t need = static_cast<size_t>(bytesPerLine_) * static_cast<size_t>(height_);
            if (newest->bytesused >= need || newest->bytesused == 0) {
                const cv::Mat yuyv(height_, width_, CV_8UC2, m.data, static_cast<size_t>(bytesPerLine_));
                cv::cvtColor(yuyv, frame->image, cv::COLOR_YUV2BGR_YUYV);
            }
        } else {
            const cv::Mat jpeg(1, static_cast<int>(newest->bytesused), CV_8U, m.data);
            frame->image = cv::imdecode(jpeg, cv::IMREAD_COLOR);
        }
    }
    // The conversion copied the pixels out: the buffer can go back now.
    if (xioctl(fd_.get(), VIDIOC_QBUF, &*newest) < 0) fail("queue a buffer on", errno);
    if (frame->image.empty()) return true;  // a torn or undecodable frame: skip it
    frame->sequence = sequence_++;
    frame->timestamp = static_cast<double>(newest->timestamp.tv_sec) + newest->timestamp.tv_usec * 1e-6;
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
