// `content capture DEVICE`: live content from a V4L2 capture device the
// client passed (or, from root and the daemon's user, named). The device is
// opened and started on the worker (STREAMON may block); its frames are then
// read on the loop when its fd is readable (daemon/capture_input.hpp).
#include <sys/epoll.h>

#include <cstdio>

#include "daemon/daemon.hpp"

namespace keystone::daemon {

namespace {

void logLine(const std::string& line) { std::fprintf(stderr, "keystoned: %s\n", line.c_str()); }

}  // namespace

std::optional<nlohmann::json> Daemon::setCapture(const ContentSpec& spec, std::shared_ptr<drivers::UniqueFd> fd,
                                                 const std::string& name, uint64_t client) {
    const int width = config_.contentWidth, height = config_.contentHeight;
    ContentSpec opened = spec;
    opened.value = name;
    // The display's GPU, read here on the loop: the worker allocates the
    // capture's buffers on it (a render node of its own, not the display's
    // descriptor).
    drivers::ContentGpu gpu = display_ ? display_->contentGpu() : drivers::ContentGpu{};
    auto job = [this, opened, fd, width, height, client, gpu]() -> Worker::Completion {
        std::shared_ptr<Content> made;
        std::string error;
        try {
            // The descriptor goes to the capture, which closes it.
            made = std::make_shared<Content>(opened, width, height, fd ? fd->release() : -1, gpu);
        } catch (const std::exception& e) {
            error = e.what();
        }
        return [this, made, error, fd, client, width, height] {
            if (!made) {
                server_->reply(client, errorReply(errc::kFailed, error));
                return;
            }
            std::shared_ptr<Content> old = std::move(content_);
            content_ = made;
            contentName_ = fd ? content_->spec().value : std::string();
            watchContent();
            saveState();
            logLine("content: capture from " + content_->capture()->status().value("device", std::string()));
            server_->reply(client, okReply({{"content", contentJson(*content_, contentName_, width, height)}}));
            if (old) worker_->post([old]() mutable -> Worker::Completion { old.reset(); return {}; }, true);
        };
    };
    if (!worker_->post(std::move(job)))
        return errorReply(errc::kBusy, "the daemon's file worker is full; try again shortly");
    return std::nullopt;
}

void Daemon::watchContent() {
    contentIo_.reset();
    CaptureInput* capture = content_ ? content_->capture() : nullptr;
    if (!capture || capture->pollFd() < 0) return;
    std::weak_ptr<Content> watched = content_;
    contentIo_ = loop_.addIo(capture->pollFd(), EPOLLIN, [this, watched](uint32_t revents) {
        const std::shared_ptr<Content> content = watched.lock();
        if (!content || !content->capture()) return;
        CaptureInput& c = *content->capture();
        if (c.onReadable(revents)) return;
        // Gone: the watch stops before the device closes, the last frame
        // stays on the projector, and status says why.
        contentIo_.disable();
        c.release();
        logLine("content: " + c.lost() + "; the last frame stays");
        server_->broadcast({{"event", "content"}, {"lost", c.lost()}});
    });
}

}  // namespace keystone::daemon
