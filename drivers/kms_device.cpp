#include "drivers/kms_device.hpp"

#include <fcntl.h>
#include <xf86drm.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace keystone::drivers::kms {

namespace {

[[noreturn]] void fail(const std::string& what, const std::string& path, int err) {
    throw std::runtime_error("Failed to " + what + " on " + path + ": " + std::strerror(err));
}

// The refresh rate the mode really has, as the kernel's drm_mode_vrefresh
// computes it but without rounding to an integer: pixel clock over pixels per
// frame, doubled for interlaced modes (two fields per frame), halved for
// double scan.
double refreshOf(const drmModeModeInfo& m) {
    if (m.htotal == 0 || m.vtotal == 0) return m.vrefresh;
    double num = m.clock * 1000.0;
    double den = static_cast<double>(m.htotal) * m.vtotal;
    if (m.flags & DRM_MODE_FLAG_INTERLACE) num *= 2;
    if (m.flags & DRM_MODE_FLAG_DBLSCAN) den *= 2;
    if (m.vscan > 1) den *= m.vscan;
    return num / den;
}

ConnectorStatus statusOf(drmModeConnection c) {
    switch (c) {
        case DRM_MODE_CONNECTED: return ConnectorStatus::Connected;
        case DRM_MODE_DISCONNECTED: return ConnectorStatus::Disconnected;
        default: return ConnectorStatus::Unknown;
    }
}

std::string connectorName(const drmModeConnector& c) {
    const char* type = drmModeGetConnectorTypeName(c.connector_type);
    return std::string(type ? type : "Unknown") + "-" + std::to_string(c.connector_type_id);
}

}  // namespace

std::vector<std::string> cardPaths() {
    std::vector<std::pair<int, std::string>> found;
    std::error_code ec;
    for (const auto& entry : std::filesystem::directory_iterator("/dev/dri", ec)) {
        const std::string name = entry.path().filename().string();
        if (name.rfind("card", 0) != 0 || name.size() == 4) continue;
        const std::string digits = name.substr(4);
        if (!std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) continue;
        found.emplace_back(std::stoi(digits), entry.path().string());
    }
    std::sort(found.begin(), found.end());
    std::vector<std::string> out;
    for (auto& f : found) out.push_back(std::move(f.second));
    return out;
}

KmsDevice KmsDevice::open(const std::string& path) {
    KmsDevice d;
    d.path_ = path;
    d.fd_.reset(::open(path.c_str(), O_RDWR | O_CLOEXEC | O_NONBLOCK));
    if (!d.fd_) throw std::runtime_error("Failed to open " + path + ": " + std::strerror(errno));
    // Universal planes first: atomic implies it, but asking explicitly keeps
    // older kernels listing the primary plane too.
    drmSetClientCap(d.fd(), DRM_CLIENT_CAP_UNIVERSAL_PLANES, 1);
    d.atomic_ = drmSetClientCap(d.fd(), DRM_CLIENT_CAP_ATOMIC, 1) == 0;
    return d;
}

Card KmsDevice::describe(bool probe) {
    Card card;
    card.path = path_;
    card.atomic = atomic_;
    if (drmVersionPtr v = drmGetVersion(fd())) {
        card.driver = v->name ? v->name : "";
        drmFreeVersion(v);
    }
    properties_.clear();
    modes_.clear();

    const DrmPtr<drmModeRes> res(drmModeGetResources(fd()));
    if (!res) {
        // A render-only GPU answers EOPNOTSUPP (or EINVAL on older kernels).
        if (errno == EOPNOTSUPP || errno == EINVAL) {
            card.modesetting = false;
            return card;
        }
        fail("read the mode-setting resources", path_, errno);
    }

    // Property ids by name, per object: commits set properties by id, and
    // ids differ between drivers and boots.
    auto readProperties = [&](uint32_t id, uint32_t type, auto&& each) {
        const DrmPtr<drmModeObjectProperties> props(drmModeObjectGetProperties(fd(), id, type));
        if (!props) fail("read the properties of object " + std::to_string(id), path_, errno);
        auto& names = properties_[id];
        for (uint32_t i = 0; i < props->count_props; ++i) {
            const DrmPtr<drmModePropertyRes> prop(drmModeGetProperty(fd(), props->props[i]));
            if (!prop) continue;
            names[prop->name] = prop->prop_id;
            each(std::string(prop->name), props->prop_values[i]);
        }
    };

    for (int i = 0; i < res->count_crtcs; ++i) {
        const DrmPtr<drmModeCrtc> crtc(drmModeGetCrtc(fd(), res->crtcs[i]));
        if (!crtc) fail("read CRTC " + std::to_string(res->crtcs[i]), path_, errno);
        card.crtcs.push_back({crtc->crtc_id, crtc->mode_valid != 0});
        readProperties(crtc->crtc_id, DRM_MODE_OBJECT_CRTC, [](const std::string&, uint64_t) {});
    }
    for (int i = 0; i < res->count_encoders; ++i) {
        const DrmPtr<drmModeEncoder> enc(drmModeGetEncoder(fd(), res->encoders[i]));
        if (!enc) fail("read encoder " + std::to_string(res->encoders[i]), path_, errno);
        card.encoders.push_back({enc->encoder_id, enc->possible_crtcs, enc->crtc_id});
    }
    for (int i = 0; i < res->count_connectors; ++i) {
        const uint32_t id = res->connectors[i];
        const DrmPtr<drmModeConnector> conn(probe ? drmModeGetConnector(fd(), id)
                                                  : drmModeGetConnectorCurrent(fd(), id));
        // A connector can vanish between the two calls (DP MST unplug).
        if (!conn) continue;
        Connector c;
        c.id = conn->connector_id;
        c.name = connectorName(*conn);
        c.status = statusOf(conn->connection);
        c.currentEncoder = conn->encoder_id;
        c.encoders.assign(conn->encoders, conn->encoders + conn->count_encoders);
        auto& raw = modes_[c.id];
        for (int m = 0; m < conn->count_modes; ++m) {
            const drmModeModeInfo& info = conn->modes[m];
            raw.push_back(info);
            c.modes.push_back({info.name, info.hdisplay, info.vdisplay, refreshOf(info),
                               (info.type & DRM_MODE_TYPE_PREFERRED) != 0,
                               (info.flags & DRM_MODE_FLAG_INTERLACE) != 0});
        }
        readProperties(c.id, DRM_MODE_OBJECT_CONNECTOR, [](const std::string&, uint64_t) {});
        card.connectors.push_back(std::move(c));
    }

    const DrmPtr<drmModePlaneRes> planes(drmModeGetPlaneResources(fd()));
    if (!planes) fail("read the planes", path_, errno);
    for (uint32_t i = 0; i < planes->count_planes; ++i) {
        const DrmPtr<drmModePlane> plane(drmModeGetPlane(fd(), planes->planes[i]));
        if (!plane) fail("read plane " + std::to_string(planes->planes[i]), path_, errno);
        Plane p;
        p.id = plane->plane_id;
        p.possibleCrtcs = plane->possible_crtcs;
        p.formats.assign(plane->formats, plane->formats + plane->count_formats);
        readProperties(p.id, DRM_MODE_OBJECT_PLANE, [&](const std::string& name, uint64_t value) {
            if (name == "type") {
                p.type = value == DRM_PLANE_TYPE_PRIMARY  ? PlaneType::Primary
                         : value == DRM_PLANE_TYPE_CURSOR ? PlaneType::Cursor
                                                          : PlaneType::Overlay;
            } else if (name == "IN_FORMATS" && value != 0) {
                const DrmPtr<drmModePropertyBlobRes> blob(
                    drmModeGetPropertyBlob(fd(), static_cast<uint32_t>(value)));
                if (!blob) return;
                p.inFormats = true;
                drmModeFormatModifierIterator it{};
                while (drmModeFormatModifierBlobIterNext(blob.get(), &it)) p.modifiers[it.fmt].push_back(it.mod);
            }
        });
        card.planes.push_back(std::move(p));
    }
    return card;
}

const drmModeModeInfo& KmsDevice::rawMode(uint32_t connectorId, std::size_t index) const {
    const auto it = modes_.find(connectorId);
    if (it == modes_.end() || index >= it->second.size())
        throw std::out_of_range("no mode " + std::to_string(index) + " on connector " + std::to_string(connectorId));
    return it->second[index];
}

uint32_t KmsDevice::property(uint32_t objectId, const std::string& name) const {
    const auto obj = properties_.find(objectId);
    if (obj == properties_.end()) return 0;
    const auto it = obj->second.find(name);
    return it == obj->second.end() ? 0 : it->second;
}

std::vector<Card> describeCards(std::vector<std::string>* problems) {
    std::vector<Card> cards;
    for (const std::string& path : cardPaths()) {
        try {
            cards.push_back(KmsDevice::open(path).describe(true));
        } catch (const std::exception& e) {
            if (problems) problems->push_back(e.what());
        }
    }
    return cards;
}

}  // namespace keystone::drivers::kms
