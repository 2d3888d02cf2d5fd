#include "daemon/capture_input.hpp"

#include <sys/epoll.h>
#include <unistd.h>

#include <opencv2/imgproc.hpp>
#include <stdexcept>

#ifdef KEYSTONE_HAVE_V4L2
#include "drivers/v4l2_source.hpp"
#endif

namespace keystone::daemon {

CaptureInput::CaptureInput(int fd, const std::string& name, cv::Size contentSize)
    : name_(name), size_(contentSize), frame_(contentSize, CV_8UC3, cv::Scalar::all(0)) {
#ifdef KEYSTONE_HAVE_V4L2
    drivers::V4l2Options o;
    o.device = name;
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
    if (fd >= 0) ::close(fd);
    throw std::runtime_error(name + ": V4L2 capture is not built in (KEYSTONE_V4L2=OFF)");
#endif
}

CaptureInput::~CaptureInput() = default;

int CaptureInput::pollFd() const { return source_ && lost_.empty() ? source_->pollFd() : -1; }

bool CaptureInput::onReadable(uint32_t revents) {
    if (!source_ || !lost_.empty()) return false;
    if (revents & (EPOLLERR | EPOLLHUP)) {
        lost_ = description_ + ": device error or hang-up";
        return false;
    }
    drivers::Frame f;
    try {
        if (!source_->next(&f)) {
            lost_ = description_ + ": stream ended";
            return false;
        }
    } catch (const std::exception& e) {
        // A vanished device (ENODEV) and any other failure of the stream
        // alike: the content stops here, the daemon goes on.
        lost_ = e.what();
        return false;
    }
    if (f.image.empty()) return true;  // a spurious wake-up or a torn buffer
    cv::Mat fitted;
    if (f.image.size() == size_) fitted = f.image;  // converted into a fresh Mat already
    else cv::resize(f.image, fitted, size_, 0, 0, cv::INTER_AREA);
    frame_ = fitted;
    ++frames_;
    return true;
}

void CaptureInput::release() { source_.reset(); }

nlohmann::json CaptureInput::status() const {
    nlohmann::json j = {{"device", description_}, {"frames", frames_}};
    if (source_) j["frame_rate"] = source_->frameRate();
    if (!lost_.empty()) j["lost"] = lost_;
    return j;
}

}  // namespace keystone::daemon
