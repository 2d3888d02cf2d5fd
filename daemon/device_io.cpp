#include "daemon/device_io.hpp"

#include <utility>

namespace keystone::daemon {

DeviceIo::DeviceIo(EventLoop& loop, uint32_t events, std::function<void(uint32_t)> callback)
    : loop_(loop), events_(events), callback_(std::move(callback)) {}

bool DeviceIo::follow(int fd, uint64_t generation) {
    if (fd == fd_ && (fd < 0 || generation == generation_)) return false;
    // The old source goes first: its file may be closed already, and the
    // new one may carry its number.
    io_.reset();
    fd_ = fd;
    generation_ = generation;
    if (fd >= 0) io_ = loop_.addIo(fd, events_, [this](uint32_t revents) { callback_(revents); });
    return true;
}

}  // namespace keystone::daemon
