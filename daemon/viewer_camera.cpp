// The viewer camera of `calibrate surface --camera DEVICE`: a second camera
// placed where the audience is (a USB webcam on V4L2, or a libcamera
// camera), opened for one photograph and closed again. Runs on the worker:
// it waits on the device's fd with poll(), never on the loop.
#include <poll.h>

#include <chrono>
#include <memory>
#include <stdexcept>

#include "daemon/surface_mode.hpp"
#ifdef KEYSTONE_HAVE_LIBCAMERA
#include "drivers/libcamera_source.hpp"
#endif
#ifdef KEYSTONE_HAVE_V4L2
#include "drivers/v4l2_source.hpp"
#endif

namespace keystone::daemon {

namespace {

std::unique_ptr<drivers::FrameSource> openViewerCamera(const std::string& camera, cv::Size size) {
    const bool node = camera.rfind("/dev/", 0) == 0;
#ifdef KEYSTONE_HAVE_V4L2
    if (node) {
        drivers::V4l2Options o;
        o.device = camera;
        o.width = size.width;
        o.height = size.height;
        o.frameRate = 30;
        return std::make_unique<drivers::V4l2Source>(o);
    }
#endif
#ifdef KEYSTONE_HAVE_LIBCAMERA
    if (!node) {
        drivers::LibcameraOptions o;
        o.id = camera;
        o.width = size.width;
        o.height = size.height;
        o.frameRate = 30;
        return std::make_unique<drivers::LibcameraSource>(o);
    }
#endif
    (void)size;
    throw std::runtime_error(camera + ": this build has no " + std::string(node ? "V4L2" : "libcamera") +
                             " support (KEYSTONE_" + (node ? "V4L2" : "LIBCAMERA") + "=OFF)");
}

}  // namespace

cv::Mat captureViewerCamera(const std::string& camera, cv::Size size, double settleSeconds, double timeoutSeconds) {
    std::unique_ptr<drivers::FrameSource> source;
    try {
        source = openViewerCamera(camera, size);
    } catch (const std::exception& e) {
        throw std::runtime_error(std::string("viewer camera: ") + e.what());
    }
    // The frames of the first moments are the auto-exposure's: the last one
    // after `settleSeconds` is the photograph.
    using Clock = std::chrono::steady_clock;
    const auto start = Clock::now();
    const auto seconds = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
    cv::Mat last;
    int frames = 0;
    while (seconds() < timeoutSeconds) {
        if (source->pollFd() >= 0) {
            pollfd p{source->pollFd(), POLLIN, 0};
            const int left = static_cast<int>(1000 * (timeoutSeconds - seconds())) + 1;
            if (::poll(&p, 1, left) < 0 && errno != EINTR)
                throw std::runtime_error("viewer camera " + camera + ": poll failed");
        }
        drivers::Frame f;
        if (!source->next(&f)) throw std::runtime_error("viewer camera " + camera + ": the stream ended");
        if (f.image.empty()) continue;
        last = f.image;
        ++frames;
        if (seconds() >= settleSeconds && frames >= 3) return last.clone();
    }
    throw std::runtime_error("viewer camera " + camera + ": " + std::to_string(frames) + " frames in " +
                             std::to_string(static_cast<int>(timeoutSeconds)) + " s, too few to take a photograph");
}

}  // namespace keystone::daemon
