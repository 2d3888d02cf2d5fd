// A plain description of a DRM/KMS device: its connectors, encoders, CRTCs
// and planes, with the properties the display needs to choose a pipeline.
// Built from a real device by kms_device.cpp (drmModeGetResources & co.),
// written by hand in the tests from published `modetest` listings. No
// libdrm types here, so the choice (kms_choice.hpp) is pure and testable
// on a machine without /dev/dri.
//
// Object ids are the kernel's; the bitmasks `possibleCrtcs` index the
// card's `crtcs` vector in the order the kernel lists them (that is what
// encoder->possible_crtcs and plane->possible_crtcs mean in libdrm).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace keystone::drivers::kms {

// DRM fourcc, as drm_fourcc.h's fourcc_code() (little-endian 'XR24').
constexpr uint32_t fourcc(char a, char b, char c, char d) {
    return static_cast<uint32_t>(static_cast<unsigned char>(a)) |
           (static_cast<uint32_t>(static_cast<unsigned char>(b)) << 8) |
           (static_cast<uint32_t>(static_cast<unsigned char>(c)) << 16) |
           (static_cast<uint32_t>(static_cast<unsigned char>(d)) << 24);
}
constexpr uint32_t kXrgb8888 = fourcc('X', 'R', '2', '4');
constexpr uint32_t kArgb8888 = fourcc('A', 'R', '2', '4');
// "XR24": the four characters, for listings and messages.
std::string fourccName(uint32_t format);

enum class ConnectorStatus { Connected, Disconnected, Unknown };
const char* toString(ConnectorStatus s);

struct Mode {
    std::string name;  // "1920x1080", as the kernel names it
    int width = 0;
    int height = 0;
    double refreshHz = 0;  // from the pixel clock and totals, not the rounded vrefresh
    bool preferred = false;
    bool interlaced = false;
};

struct Connector {
    uint32_t id = 0;
    std::string name;  // type name and type index: "HDMI-A-1", "Virtual-1"
    ConnectorStatus status = ConnectorStatus::Unknown;
    std::vector<Mode> modes;       // in the kernel's order
    std::vector<uint32_t> encoders;  // ids of the encoders it can use
    uint32_t currentEncoder = 0;     // 0: none
};

struct Encoder {
    uint32_t id = 0;
    uint32_t possibleCrtcs = 0;  // bit i: Card::crtcs[i]
    uint32_t currentCrtc = 0;    // id, 0: none
};

struct Crtc {
    uint32_t id = 0;
    bool active = false;  // scanning out now (a mode is set)
};

enum class PlaneType { Overlay, Primary, Cursor };
const char* toString(PlaneType t);

struct Plane {
    uint32_t id = 0;
    PlaneType type = PlaneType::Overlay;  // the "type" property
    uint32_t possibleCrtcs = 0;           // bit i: Card::crtcs[i]
    std::vector<uint32_t> formats;        // fourccs the plane scans out
    // The plane has an IN_FORMATS blob: the format/modifier pairs it takes.
    // Without one only implicit modifiers can be used.
    bool inFormats = false;
    std::map<uint32_t, std::vector<uint64_t>> modifiers;  // by fourcc, from IN_FORMATS
};

struct Card {
    std::string path;    // "/dev/dri/card1"
    std::string driver;  // "vc4", "virtio_gpu"
    // False where the node has no mode-setting resources at all (a render-
    // only GPU such as the Pi 4's v3d: drmModeGetResources fails).
    bool modesetting = true;
    bool atomic = false;  // DRM_CLIENT_CAP_ATOMIC accepted
    std::vector<Connector> connectors;
    std::vector<Encoder> encoders;
    std::vector<Crtc> crtcs;
    std::vector<Plane> planes;

    const Encoder* encoder(uint32_t id) const;
    // Index of the CRTC in `crtcs`, -1 when there is none with that id.
    int crtcIndex(uint32_t id) const;
};

// A kmsprint-like listing: per card its connectors with status and modes,
// CRTCs, and planes with types, CRTCs and formats. "no DRM devices" for none.
std::string formatListing(const std::vector<Card>& cards);

}  // namespace keystone::drivers::kms
