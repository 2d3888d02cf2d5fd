#include "drivers/kms_model.hpp"

#include <cstdio>

namespace keystone::drivers::kms {

std::string fourccName(uint32_t format) {
    // drm_fourcc.h marks big-endian variants with bit 31, which is not part
    // of the fourth character.
    const bool bigEndian = (format & (1u << 31)) != 0;
    format &= ~(1u << 31);
    std::string s(4, ' ');
    for (int i = 0; i < 4; ++i) {
        const char c = static_cast<char>((format >> (8 * i)) & 0xff);
        s[static_cast<std::size_t>(i)] = (c >= 0x20 && c < 0x7f) ? c : '?';
    }
    if (bigEndian) s += "(BE)";
    return s;
}

const char* toString(ConnectorStatus s) {
    switch (s) {
        case ConnectorStatus::Connected: return "connected";
        case ConnectorStatus::Disconnected: return "disconnected";
        case ConnectorStatus::Unknown: return "unknown";
    }
    return "?";
}

const char* toString(PlaneType t) {
    switch (t) {
        case PlaneType::Overlay: return "overlay";
        case PlaneType::Primary: return "primary";
        case PlaneType::Cursor: return "cursor";
    }
    return "?";
}

const Encoder* Card::encoder(uint32_t id) const {
    for (const auto& e : encoders)
        if (e.id == id) return &e;
    return nullptr;
}

int Card::crtcIndex(uint32_t id) const {
    for (std::size_t i = 0; i < crtcs.size(); ++i)
        if (crtcs[i].id == id) return static_cast<int>(i);
    return -1;
}

std::string formatListing(const std::vector<Card>& cards) {
    if (cards.empty()) return "no DRM devices\n";
    std::string out;
    char buf[160];
    for (const Card& card : cards) {
        out += card.path + " (" + (card.driver.empty() ? "?" : card.driver) + ")";
        if (!card.modesetting) {
            out += ": no mode-setting resources (render only)\n";
            continue;
        }
        out += card.atomic ? "\n" : ": no atomic mode setting\n";
        for (const Connector& c : card.connectors) {
            std::snprintf(buf, sizeof buf, "  Connector %u %s: %s\n", c.id, c.name.c_str(), toString(c.status));
            out += buf;
            for (const Mode& m : c.modes) {
                std::snprintf(buf, sizeof buf, "    %dx%d%s@%.2f%s\n", m.width, m.height, m.interlaced ? "i" : "",
                              m.refreshHz, m.preferred ? " preferred" : "");
                out += buf;
            }
        }
        for (const Crtc& c : card.crtcs) {
            std::snprintf(buf, sizeof buf, "  CRTC %u%s\n", c.id, c.active ? " active" : "");
            out += buf;
        }
        for (const Plane& p : card.planes) {
            std::string crtcs;
            for (std::size_t i = 0; i < card.crtcs.size() && i < 32; ++i)
                if (p.possibleCrtcs >> i & 1u) {
                    // Appended piece by piece: `"," + std::string` makes GCC 12
                    // warn of an overlapping memcpy (-Wrestrict) it cannot rule out.
                    if (!crtcs.empty()) crtcs += ',';
                    crtcs += std::to_string(card.crtcs[i].id);
                }
            std::snprintf(buf, sizeof buf, "  Plane %u %s, CRTCs %s%s:", p.id, toString(p.type),
                          crtcs.empty() ? "none" : crtcs.c_str(), p.inFormats ? ", modifiers" : "");
            out += buf;
            for (uint32_t f : p.formats) {
                out += ' ';
                out += fourccName(f);
            }
            out += "\n";
        }
    }
    return out;
}

}  // namespace keystone::drivers::kms
