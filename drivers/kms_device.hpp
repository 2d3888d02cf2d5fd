// A DRM card node, read into the plain description of kms_model.hpp, plus
// what an atomic commit needs that the description leaves out: property ids
// by name and the kernel's mode structs. Only built with KEYSTONE_KMS.
#pragma once

#include <xf86drmMode.h>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "drivers/kms_model.hpp"
#include "drivers/unique_fd.hpp"

namespace keystone::drivers::kms {

// Owners of libdrm's allocations.
struct DrmFree {
    void operator()(drmModeRes* p) const { drmModeFreeResources(p); }
    void operator()(drmModePlaneRes* p) const { drmModeFreePlaneResources(p); }
    void operator()(drmModeConnector* p) const { drmModeFreeConnector(p); }
    void operator()(drmModeEncoder* p) const { drmModeFreeEncoder(p); }
    void operator()(drmModeCrtc* p) const { drmModeFreeCrtc(p); }
    void operator()(drmModePlane* p) const { drmModeFreePlane(p); }
    void operator()(drmModeObjectProperties* p) const { drmModeFreeObjectProperties(p); }
    void operator()(drmModePropertyRes* p) const { drmModeFreeProperty(p); }
    void operator()(drmModePropertyBlobRes* p) const { drmModeFreePropertyBlob(p); }
    void operator()(drmModeAtomicReq* p) const { drmModeAtomicFree(p); }
};
template <typename T>
using DrmPtr = std::unique_ptr<T, DrmFree>;

// The /dev/dri/card* nodes, in numeric order.
std::vector<std::string> cardPaths();

class KmsDevice {
public:
    // Opens the node read-write and asks for universal planes (primary and
    // cursor planes as planes) and atomic mode setting. Throws
    // std::runtime_error: "Failed to open /dev/dri/card0: Permission denied".
    // A driver that refuses DRM_CLIENT_CAP_ATOMIC is opened anyway (for
    // listing); Card::atomic says so.
    static KmsDevice open(const std::string& path);

    KmsDevice(KmsDevice&&) noexcept = default;
    KmsDevice& operator=(KmsDevice&&) noexcept = default;

    int fd() const { return fd_.get(); }
    const std::string& path() const { return path_; }

    // Reads the resources and the properties. `probe` makes the kernel
    // detect the connectors again (slow on HDMI: it reads the EDID); without
    // it the last known state is returned. Throws std::runtime_error on
    // a failing ioctl, naming it.
    Card describe(bool probe = true);

    // The kernel's mode `index` of connector `connectorId`, as last read.
    const drmModeModeInfo& rawMode(uint32_t connectorId, std::size_t index) const;
    // Property id by name, as last read; 0 when the object has no such
    // property.
    uint32_t property(uint32_t objectId, const std::string& name) const;

private:
    KmsDevice() = default;

    std::string path_;
    UniqueFd fd_;
    bool atomic_ = false;
    std::map<uint32_t, std::map<std::string, uint32_t>> properties_;
    std::map<uint32_t, std::vector<drmModeModeInfo>> modes_;
};

// Every card node described (probing its connectors); nodes that cannot be
// opened or read are left out and reported in `problems`.
std::vector<Card> describeCards(std::vector<std::string>* problems);

}  // namespace keystone::drivers::kms
