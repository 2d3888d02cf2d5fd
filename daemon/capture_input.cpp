#include "daemon/capture_input.hpp"

#include <fcntl.h>
#include <sys/epoll.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "drivers/unique_fd.hpp"
#ifdef KEYSTONE_HAVE_V4L2
#include "drivers/v4l2_source.hpp"
#endif

namespace keystone::daemon {

CaptureInput::CaptureInput(int fd, const std::string& name, cv::Size contentSize, const drivers::ContentGpu& gpu)
    : name_(name), size_(contentSize), frame_(contentSize, CV_8UC3, cv::Scalar::all(0)) {
#ifdef KEYSTONE_HAVE_V4L2
    drivers::UniqueFd device(fd);
    if (!device) {
        device.reset(::open(name.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
        if (!device) throw std::runtime_error("Failed to open " + name + ": " + std::strerror(errno));
    }
    drivers::ContentGpu target = gpu;
#ifndef KEYSTONE_HAVE_V4L2_DMABUF
    if (target.absent.empty()) target.absent = "built without dma-buf capture (KEYSTONE_KMS=OFF or KEYSTONE_GL=OFF)";
    target.node.clear();
#endif
    choice_ = drivers::chooseCapturePath(target, [&](drivers::CapturePath path) -> std::string {
#ifdef KEYSTONE_HAVE_V4L2_DMABUF
        try {
            stream_ = std::make_unique<drivers::V4l2DmaBufStream>(device.get(), name, path, target);
            return {};
        } catch (const drivers::DeviceLost&) {
            throw;
        } catch (const std::exception& e) {
            return e.what();
        }
#else
        (void)path;
        return target.absent;
#endif
    });
#ifdef KEYSTONE_HAVE_V4L2_DMABUF
    if (stream_) {
        description_ = stream_->describe();
        return;  // the stream keeps its own descriptor of the device
    }
#endif
    startCopy(device.release());
#else
    (void)gpu;
    if (fd >= 0) ::close(fd);
    throw std::runtime_error(name + ": V4L2 capture is not built in (KEYSTONE_V4L2=OFF)");
#endif
}

void CaptureInput::startCopy(int fd) {
#ifdef KEYSTONE_HAVE_V4L2
    drivers::V4l2Options o;
    o.device = name_;
    o.fd = fd;
    // The size the source is sending (an HDMI input's timings), in the
    // formats read without a decode first; nothing is locked, as a capture
    // card has no exposure to hold still.
    o.width = 0;
    o.height = 0;
    o.frameRate = 0;
    o.controls.settleSeconds = 0;
    auto source = std::make_unique<drivers::V4l2Source>(o);
    description_ = source->describe();
    source_ = std::move(source);
#else
    ::close(fd);
#endif
}

CaptureInput::~CaptureInput() = default;

int CaptureInput::pollFd() const {
    if (!lost_.empty()) return -1;
#ifdef KEYSTONE_HAVE_V4L2_DMABUF
    if (stream_) return stream_->pollFd();
#endif
    return source_ ? source_->pollFd() : -1;
}

bool CaptureInput::onReadable(uint32_t revents) {
    if (pollFd() < 0) return false;
    if (revents & (EPOLLERR | EPOLLHUP)) {
        lost_ = description_ + ": device error or hang-up";
        return false;
    }
    try {
#ifdef KEYSTONE_HAVE_V4L2_DMABUF
        if (stream_) {
            // The buffer itself is the frame: nothing is copied here.
            if (std::shared_ptr<const drivers::CapturedBuffer> b = stream_->next()) {
                buffer_ = std::move(b);
                ++frames_;
            }
            return true;
        }
#endif
        drivers::Frame f;
        if (!source_->next(&f)) {
            lost_ = description_ + ": stream ended";
            return false;
        }
        if (f.image.empty()) return true;  // a spurious wake-up or a torn buffer
        cv::Mat fitted;
        if (f.image.size() == size_) fitted = f.image;  // converted into a fresh Mat already
        else cv::resize(f.image, fitted, size_, 0, 0, cv::INTER_AREA);
        frame_ = fitted;
        ++frames_;
        return true;
    } catch (const std::exception& e) {
        // A vanished device (ENODEV) and any other failure of the stream
        // alike: the content stops here, the daemon goes on.
        lost_ = e.what();
        return false;
    }
}

void CaptureInput::release() {
    // The last frame's memory stays with buffer_; the device closes.
#ifdef KEYSTONE_HAVE_V4L2_DMABUF
    stream_.reset();
#endif
    source_.reset();
}

nlohmann::json CaptureInput::status() const {
    nlohmann::json j = {{"device", description_}, {"frames", frames_}, {"path", drivers::toString(choice_.path)}};
    double rate = 0;
#ifdef KEYSTONE_HAVE_V4L2_DMABUF
    if (stream_) rate = stream_->frameRate();
#endif
    if (source_) rate = source_->frameRate();
    if (source_ || rate > 0) j["frame_rate"] = rate;
    nlohmann::json refused = nlohmann::json::object();
    if (!choice_.exportedRefused.empty())
        refused[std::string(drivers::toString(drivers::CapturePath::Exported))] = choice_.exportedRefused;
    if (!choice_.gpuRefused.empty())
        refused[std::string(drivers::toString(drivers::CapturePath::GpuBuffers))] = choice_.gpuRefused;
    // What the displays did with the frames: imported in place, or refused
    // and copied (the renderer's reason).
    const drivers::CaptureFeedback* fb = buffer_ ? buffer_->feedback.get() : nullptr;
#ifdef KEYSTONE_HAVE_V4L2_DMABUF
    if (!fb && stream_) fb = &stream_->feedback();
#endif
    bool zeroCopy = false;
    if (fb) {
        j["imported_frames"] = fb->imported;
        j["copied_frames"] = fb->copied;
        if (!fb->refused.empty()) refused["renderer"] = fb->refused;
        zeroCopy = choice_.path != drivers::CapturePath::Copy && fb->refused.empty() && fb->copied == 0;
    }
    j["zero_copy"] = zeroCopy;
    if (!refused.empty()) j["refused"] = refused;
    if (!lost_.empty()) j["lost"] = lost_;
    return j;
}

}  // namespace keystone::daemon
