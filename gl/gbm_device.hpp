// Ownership of a DRM device node and the GBM device on it, for
// EglContext::gbm(). Only built with KEYSTONE_KMS.
#pragma once

#include <optional>
#include <string>

#include "drivers/unique_fd.hpp"

struct gbm_device;

namespace keystone::gl {

class GbmDevice {
public:
    // Opens `path` (e.g. /dev/dri/renderD128) read-write and creates a GBM
    // device on it. Throws std::runtime_error naming the path and the reason.
    static GbmDevice open(const std::string& path);

    // The first /dev/dri/renderD* node, else the first /dev/dri/card*;
    // nullopt when the machine has no DRM device.
    static std::optional<std::string> findNode();

    GbmDevice(GbmDevice&& other) noexcept;
    GbmDevice& operator=(GbmDevice&& other) noexcept;
    GbmDevice(const GbmDevice&) = delete;
    GbmDevice& operator=(const GbmDevice&) = delete;
    ~GbmDevice();

    gbm_device* get() const { return device_; }
    int fd() const { return fd_.get(); }

private:
    GbmDevice() = default;

    drivers::UniqueFd fd_;
    gbm_device* device_ = nullptr;
};

}  // namespace keystone::gl
