#include "gl/gbm_device.hpp"

#include <fcntl.h>
#include <gbm.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <utility>
#include <vector>

namespace keystone::gl {

GbmDevice GbmDevice::open(const std::string& path) {
    GbmDevice dev;
    dev.fd_.reset(::open(path.c_str(), O_RDWR | O_CLOEXEC));
    if (!dev.fd_) throw std::runtime_error("Failed to open " + path + ": " + std::strerror(errno));
    dev.device_ = gbm_create_device(dev.fd_.get());
    if (!dev.device_) throw std::runtime_error("Failed to create a GBM device on " + path);
    return dev;
}

std::optional<std::string> GbmDevice::findNode() {
    std::error_code ec;
    std::vector<std::string> render, card;
    for (const auto& entry : std::filesystem::directory_iterator("/dev/dri", ec)) {
        const std::string name = entry.path().filename().string();
        if (name.starts_with("renderD")) render.push_back(entry.path().string());
        else if (name.starts_with("card")) card.push_back(entry.path().string());
    }
    // A render node needs no DRM master and is what offscreen GBM wants.
    for (auto* list : {&render, &card}) {
        if (list->empty()) continue;
        std::sort(list->begin(), list->end());
        return list->front();
    }
    return std::nullopt;
}

GbmDevice::GbmDevice(GbmDevice&& other) noexcept
    : fd_(std::move(other.fd_)), device_(std::exchange(other.device_, nullptr)) {}

GbmDevice& GbmDevice::operator=(GbmDevice&& other) noexcept {
    if (this != &other) {
        if (device_) gbm_device_destroy(device_);
        device_ = std::exchange(other.device_, nullptr);
        fd_ = std::move(other.fd_);
    }
    return *this;
}

GbmDevice::~GbmDevice() {
    if (device_) gbm_device_destroy(device_);
}

}  // namespace keystone::gl
