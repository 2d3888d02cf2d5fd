// The io source of a device that may be closed and opened again behind the
// loop's back (a DRM card after a lost master, a camera after a hang-up).
//
// epoll watches open files, not fd numbers: closing a device removes it from
// the loop's epoll set, and a device opened again in the same call usually
// gets the same, lowest free, number. An io source kept because "the fd did
// not change" then watches nothing, and the events of the new file are never
// read. The owner of the device counts the files it opened (a generation);
// the io source follows that count as well as the number.
#pragma once

#include <cstdint>
#include <functional>

#include "daemon/event_loop.hpp"

namespace keystone::daemon {

class DeviceIo {
public:
    DeviceIo(EventLoop& loop, uint32_t events, std::function<void(uint32_t revents)> callback);

    // Watches `fd` (none when negative) as the file of `generation`: the io
    // source is created again when either differs from the last call.
    // Returns whether it was. Must not be called from the callback when it
    // would re-create the source (a Source cannot die inside its callback).
    bool follow(int fd, uint64_t generation);
    bool watching() const { return static_cast<bool>(io_); }

private:
    EventLoop& loop_;
    uint32_t events_;
    std::function<void(uint32_t)> callback_;
    Source io_;
    int fd_ = -1;
    uint64_t generation_ = 0;
};

}  // namespace keystone::daemon
