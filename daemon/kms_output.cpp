#include "daemon/kms_output.hpp"

#ifdef KEYSTONE_HAVE_KMS

#include <sys/epoll.h>

#include <xf86drm.h>

#include <cstdio>
#include <cstdlib>

namespace keystone::daemon {

namespace {

void logLine(const std::string& line) { std::fprintf(stderr, "keystoned: %s\n", line.c_str()); }

}  // namespace

KmsOutput::KmsOutput(EventLoop& loop, const drivers::kms::DisplayRequest& request)
    : loop_(loop),
      uploaded_(~uint64_t{0}),
      io_(loop, EPOLLIN, [this](uint32_t) {
          kms_->handleEvents();
          armRetry();
      }) {
    drivers::kms::KmsDisplayOptions o;
    o.request = request;
    o.log = logLine;
    o.paint = [this](gl::Renderer& r, cv::Size out, bool fresh) {
        if (!frame_.content.empty()) applyFrame(r, frame_, out, &uploaded_, fresh, &uploadedMap_);
    };
    kms_ = std::make_unique<drivers::kms::KmsDisplay>(std::move(o));
    retry_ = loop_.addTimer(loop_.now(), [this](uint64_t) {
        kms_->retry();
        sync();
    });
    retry_.disable();
    watch_ = loop_.addTimer(loop_.now() + 1000000, [this](uint64_t now) {
        kms_->checkConnector();
        sync();
        watch_.setTime(now + 1000000);
        watch_.oneshot();
    });
    sync();
}

void KmsOutput::show(const ProjectorFrame& frame) {
    frame_ = frame;
    if (!kms_->up()) return;  // shown when it is back: the retry paints the latest frame
    kms_->requestFrame();
    sync();
}

drivers::ContentGpu KmsOutput::contentGpu() const {
    drivers::ContentGpu gpu;
    const gl::GlRenderer* renderer = kms_->renderer();
    if (!renderer) {
        gpu.absent = "the display is down (" + kms_->problem() + ")";
        return gpu;
    }
    const gl::DmaBufSupport& support = renderer->dmaBufSupport();
    if (!support.import) {
        gpu.absent = "the renderer imports no dma-buf (" + support.reason + ")";
        return gpu;
    }
    // Buffers for the renderer come from the card itself, opened again
    // (no DRM master needed to allocate): the same device, so an import is
    // of the GPU's own buffer.
    char* node = drmGetDeviceNameFromFd2(kms_->fd());
    if (!node) {
        gpu.absent = "the display's card has no device node";
        return gpu;
    }
    gpu.node = node;
    std::free(node);
    gpu.formatsKnown = support.formatsKnown;
    for (const gl::DmaBufFormat& f : support.formats) gpu.fourccs.push_back(f.fourcc);
    return gpu;
}

void KmsOutput::sync() {
    io_.follow(kms_->fd(), kms_->generation());
    armRetry();
}

void KmsOutput::armRetry() {
    if (const auto at = kms_->retryAtUsec()) {
        retry_.setTime(*at);
        retry_.oneshot();
    } else {
        retry_.disable();
    }
}

}  // namespace keystone::daemon

#endif
