// ioctl on a V4L2 node, retried while a signal interrupts it.
#pragma once

#include <sys/ioctl.h>

#include <cerrno>

namespace keystone::drivers {

inline int xioctl(int fd, unsigned long request, void* arg) {
    int r;
    do {
        r = ::ioctl(fd, request, arg);
    } while (r < 0 && errno == EINTR);
    return r;
}

}  // namespace keystone::drivers
