// The KMS pipeline choice on descriptions of real devices:
//  - a Raspberry Pi 4 (vc4-kms-v3d) transcribed from a published
//    `modetest` listing; vc4() says where each part comes from and what was
//    filled in;
//  - a virtio-gpu (qemu -device virtio-gpu-pci): Virtual-1 with 1280x800
//    preferred, one CRTC, a primary plane scanning out XR24 only and a
//    cursor plane (AR24), no IN_FORMATS. Not transcribed from one listing;
//    the primary plane 31 refusing AR24 matches the kernel log quoted in
//    https://github.com/pop-os/cosmic-comp/issues/136.
#include <gtest/gtest.h>

#include "drivers/kms_choice.hpp"

namespace keystone::drivers::kms {
namespace {

constexpr uint64_t kLinear = 0;
// fourcc_mod_code(BROADCOM, n) of drm_fourcc.h.
constexpr uint64_t kBroadcomTTiled = 0x0700000000000001ull;
constexpr uint64_t kBroadcomSand64 = 0x0700000000000003ull;
constexpr uint64_t kBroadcomSand128 = 0x0700000000000004ull;
constexpr uint64_t kBroadcomSand256 = 0x0700000000000005ull;
constexpr uint32_t kRgb565 = fourcc('R', 'G', '1', '6');
constexpr uint32_t kNv12 = fourcc('N', 'V', '1', '2');

// "XR24" -> its fourcc.
uint32_t code(const char* name) { return fourcc(name[0], name[1], name[2], name[3]); }

Mode mode(int w, int h, double hz, bool preferred = false, bool interlaced = false) {
    return {std::to_string(w) + "x" + std::to_string(h) + (interlaced ? "i" : ""), w, h, hz, preferred, interlaced};
}

// A progressive mode as modetest lists it: the refresh from the pixel clock
// (kHz) and the horizontal and vertical totals.
Mode timing(int w, int h, int clockKhz, int htotal, int vtotal, bool preferred = false) {
    return mode(w, h, clockKhz * 1000.0 / (static_cast<double>(htotal) * vtotal), preferred);
}

Card v3d() {
    Card c;
    c.path = "/dev/dri/card0";
    c.driver = "v3d";
    c.modesetting = false;
    return c;
}

// card1 of a Raspberry Pi 4B (8 GB, Raspberry Pi OS bullseye 2021-10-30,
// vc4-kms-v3d; the image's 5.10 kernel or the 5.15 the reporter also tried)
// with a 3440x1440 monitor on HDMI-A-1, from the `modetest` listing in the
// description of https://github.com/raspberrypi/linux/issues/4695
// (2021-11-13). Its dmesg initialises v3d on minor 0, so vc4 is card1.
//
// Read there:
//  - encoders 31 (TMDS, on CRTC 76, possible 0x08), 39 (TMDS, 0x10) and 47
//    (Virtual, the writeback TXP, 0x01);
//  - connectors 32 HDMI-A-1, connected, 35 modes, encoder 31, and 40
//    HDMI-A-2, disconnected, no modes, encoder 39. Nothing else: the VEC
//    (Composite-1) is off by default on a Pi 4, and modetest does not ask
//    for writeback connectors;
//  - HDMI-A-1's modes #0 to #4 in full and #5 up to "1920x1080 60.00";
//  - CRTCs 55, 62 and 69, idle, and 76 with fb 228 at 3440x1440;
//  - overlay planes 109, 127, 163 and 181 (possible CRTCs 0x3f) and a
//    cursor plane whose properties start at 201, all with the same 19
//    formats and the same IN_FORMATS blob: 5 modifiers, decoded below as
//    modetest decodes them (its "UNKNOWN MODIFIER"s are, from the blob,
//    SAND128, SAND64 and SAND256).
// Not readable, filled in:
//  - modes #6 to #34 are left out. The kernel sorts modes preferred first,
//    then by area, then by refresh, so none of them has more pixels than
//    1920x1080; the tests ask only for larger sizes. Mode #5 has the listed
//    60.00 as its refresh;
//  - CRTCs 83 and 90: the overlays' 0x3f makes six CRTCs (encoder 39's 0x10
//    needs a fifth), with the step of 7 of 55 to 76;
//  - the primary planes 49 to 84, step 7, one per CRTC (vc4 creates a
//    CRTC's primary plane, its IN_FORMATS blob and four properties just
//    before the CRTC; the listed planes follow the same pattern with a step
//    of 6). The atomic state of another Pi 4 (2021) in
//    https://github.com/raspberrypi/linux/issues/4446 has its first six
//    planes at these ids, plane 70 (fbcon's) on crtc-3;
//  - the other overlays, 16 from 91, step 6 (the listed 109 to 181 fall on
//    it, 181 the last), then one cursor per CRTC from 187 (the listed one is
//    199, the third); primaries and cursors possible on their own CRTC
//    only, and with the formats and IN_FORMATS of the listed planes (vc4
//    gives every plane the same).
Card vc4() {
    Card c;
    c.path = "/dev/dri/card1";
    c.driver = "vc4";
    c.atomic = true;
    c.crtcs = {{55, false}, {62, false}, {69, false}, {76, true}, {83, false}, {90, false}};
    c.encoders = {{31, 0x08, 76}, {39, 0x10, 0}, {47, 0x01, 0}};
    Connector hdmi1{32, "HDMI-A-1", ConnectorStatus::Connected,
                    {timing(3440, 1440, 319890, 3600, 1481, true),  // #0, 60.00
                     timing(3440, 1440, 533120, 3600, 1481),        // #1, 99.99
                     timing(3440, 1440, 533090, 3600, 1481),        // #2, 99.99
                     timing(2560, 1440, 241500, 2720, 1481),        // #3, 59.95
                     timing(2560, 1080, 184400, 2720, 1130),        // #4, 59.99 (userdef)
                     mode(1920, 1080, 60.0)},                       // #5
                    {31},
                    31};
    Connector hdmi2{40, "HDMI-A-2", ConnectorStatus::Disconnected, {}, {39}, 0};
    c.connectors = {hdmi1, hdmi2};

    std::vector<uint32_t> formats;
    for (const char* f : {"XR24", "AR24", "AB24", "XB24", "RG16", "BG16", "AR15", "XR15", "RG24", "BG24", "YU16",
                          "YV16", "YU12", "YV12", "NV12", "NV21", "NV16", "NV61", "P030"})
        formats.push_back(code(f));
    std::map<uint32_t, std::vector<uint64_t>> modifiers;
    for (const char* f : {"XR24", "AR24", "AB24", "XB24", "RG16", "BG16", "AR15", "XR15"})
        modifiers[code(f)] = {kBroadcomTTiled, kLinear};
    for (const char* f : {"RG24", "BG24", "YU16", "YV16", "YU12", "YV12", "NV16", "NV61"})
        modifiers[code(f)] = {kLinear};
    for (const char* f : {"NV12", "NV21"})
        modifiers[code(f)] = {kBroadcomSand128, kBroadcomSand64, kBroadcomSand256, kLinear};
    modifiers[code("P030")] = {kBroadcomSand128};
    auto plane = [&](uint32_t id, PlaneType type, uint32_t crtcs) {
        return Plane{id, type, crtcs, formats, true, modifiers};
    };
    for (uint32_t i = 0; i < 6; ++i) c.planes.push_back(plane(49 + 7 * i, PlaneType::Primary, 1u << i));
    for (uint32_t i = 0; i < 16; ++i) c.planes.push_back(plane(91 + 6 * i, PlaneType::Overlay, 0x3f));
    for (uint32_t i = 0; i < 6; ++i) c.planes.push_back(plane(187 + 6 * i, PlaneType::Cursor, 1u << i));
    return c;
}

Card virtioGpu() {
    Card c;
    c.path = "/dev/dri/card0";
    c.driver = "virtio_gpu";
    c.atomic = true;
    c.crtcs = {{34, false}};
    c.encoders = {{36, 0x1, 0}};
    c.connectors = {{35, "Virtual-1", ConnectorStatus::Connected,
                     {mode(1280, 800, 59.91, true), mode(1920, 1200, 59.95), mode(1920, 1080, 60.0),
                      mode(1600, 1200, 60.0), mode(1280, 1024, 60.02), mode(1280, 720, 60.0), mode(1024, 768, 60.0),
                      mode(800, 600, 60.32), mode(640, 480, 59.94)},
                     {36},
                     0}};
    c.planes = {{31, PlaneType::Primary, 0x1, {kXrgb8888}, false, {}},
                {32, PlaneType::Cursor, 0x1, {kArgb8888}, false, {}}};
    return c;
}

DisplayChoice ok(const ChoiceResult& r) {
    if (const auto* e = std::get_if<ChoiceError>(&r)) ADD_FAILURE() << e->message;
    const auto* c = std::get_if<DisplayChoice>(&r);
    return c ? *c : DisplayChoice{};
}

std::string error(const ChoiceResult& r) {
    if (const auto* e = std::get_if<ChoiceError>(&r)) return e->message;
    return "(no error)";
}

TEST(KmsChoice, RaspberryPi4PreferredModeOnHdmi1SkippingTheRenderOnlyCard) {
    const std::vector<Card> cards{v3d(), vc4()};
    const DisplayChoice c = ok(chooseDisplay(cards, {}));
    EXPECT_EQ(c.card, 1u);
    const Card& card = cards[c.card];
    EXPECT_EQ(card.connectors[c.connector].name, "HDMI-A-1");
    EXPECT_EQ(c.mode, 0u);  // the preferred one, not the 99.99 Hz modes of the same size
    const Mode& m = card.connectors[c.connector].modes[c.mode];
    EXPECT_EQ(m.width, 3440);
    EXPECT_EQ(m.height, 1440);
    EXPECT_NEAR(m.refreshHz, 60.0, 0.005);
    EXPECT_EQ(card.crtcs[c.crtc].id, 76u);  // the only one encoder 31 reaches, driving HDMI-A-1 now
    EXPECT_EQ(card.planes[c.plane].type, PlaneType::Primary);
    EXPECT_EQ(card.planes[c.plane].id, 70u);  // CRTC 76's own primary plane
    EXPECT_EQ(c.format, kXrgb8888);
    EXPECT_EQ(c.modifiers, (std::vector<uint64_t>{kBroadcomTTiled, kLinear}));  // in IN_FORMATS' order
    EXPECT_EQ(describeChoice(cards, c),
              "/dev/dri/card1 HDMI-A-1 3440x1440@60.00 on CRTC 76, primary plane 70 XR24 (2 modifiers)");
}

TEST(KmsChoice, VirtioGpuPreferredModeAndPrimaryPlaneNotTheCursor) {
    const std::vector<Card> cards{virtioGpu()};
    const DisplayChoice c = ok(chooseDisplay(cards, {}));
    const Card& card = cards[0];
    EXPECT_EQ(card.connectors[c.connector].name, "Virtual-1");
    EXPECT_EQ(card.connectors[c.connector].modes[c.mode].width, 1280);
    EXPECT_EQ(card.connectors[c.connector].modes[c.mode].height, 800);
    EXPECT_EQ(card.planes[c.plane].id, 31u);
    EXPECT_EQ(c.format, kXrgb8888);
    EXPECT_TRUE(c.modifiers.empty());  // no IN_FORMATS: implicit modifiers
}

TEST(KmsChoice, ConfiguredModeWithAndWithoutRefresh) {
    const std::vector<Card> cards{v3d(), vc4()};
    // The index of the chosen mode among HDMI-A-1's (the listing's #n).
    auto chosen = [&](const std::string& text) {
        DisplayRequest r;
        r.mode = parseModeRequest(text);
        EXPECT_TRUE(r.mode) << text;
        return ok(chooseDisplay(cards, r)).mode;
    };
    EXPECT_EQ(chosen("3440x1440"), 0u);      // the preferred timing wins within its size
    EXPECT_EQ(chosen("3440x1440@60"), 0u);
    EXPECT_EQ(chosen("3440x1440@100"), 1u);  // 99.992 (533.12 MHz) is nearer than 99.987
    EXPECT_EQ(chosen("3440x1440@99.98"), 2u);
    EXPECT_EQ(chosen("2560x1440"), 3u);
    EXPECT_EQ(chosen("2560x1440@59.94"), 3u);  // 59.95 is within half a hertz
    EXPECT_EQ(chosen("2560x1080@60"), 4u);

    DisplayRequest bad;
    bad.mode = ModeRequest{3840, 2160, 60.0};
    EXPECT_EQ(error(chooseDisplay(cards, bad)).rfind("connector HDMI-A-1 on /dev/dri/card1 has no mode 3840x2160@60 "
                                                     "(modes: 3440x1440@60.00, 3440x1440@99.99, 3440x1440@99.99, "
                                                     "2560x1440@59.95, 2560x1080@59.99",
                                                     0),
              0u)
        << error(chooseDisplay(cards, bad));
    bad.mode = ModeRequest{3440, 1440, 50.0};  // the size exists, the rate does not
    EXPECT_NE(error(chooseDisplay(cards, bad)).find("has no mode 3440x1440@50 "), std::string::npos);
}

TEST(KmsChoice, DisconnectedConnectorsAreSkipped) {
    Card card = vc4();
    card.connectors[0].status = ConnectorStatus::Disconnected;
    card.connectors[0].modes.clear();
    card.connectors[1].status = ConnectorStatus::Connected;
    card.connectors[1].modes = {mode(1920, 1080, 60.0, true)};
    const std::vector<Card> cards{v3d(), card};
    const DisplayChoice c = ok(chooseDisplay(cards, {}));
    EXPECT_EQ(card.connectors[c.connector].name, "HDMI-A-2");
    EXPECT_EQ(card.crtcs[c.crtc].id, 83u);    // encoder 39's, not the busy 76
    EXPECT_EQ(card.planes[c.plane].id, 77u);  // its own primary plane

    DisplayRequest r;
    r.connector = "HDMI-A-1";
    EXPECT_EQ(error(chooseDisplay(cards, r)), "connector HDMI-A-1 on /dev/dri/card1 is disconnected");
}

TEST(KmsChoice, ConfiguredConnectorAndCard) {
    const std::vector<Card> cards{v3d(), vc4()};
    DisplayRequest r;
    r.connector = "HDMI-A-2";
    EXPECT_EQ(error(chooseDisplay(cards, r)), "connector HDMI-A-2 on /dev/dri/card1 is disconnected");

    // A connector without hot-plug detection (a composite output) says
    // "unknown"; asked for by name it is used when it has modes.
    Card unknown = vc4();
    unknown.connectors[1].status = ConnectorStatus::Unknown;
    unknown.connectors[1].modes = {mode(720, 480, 59.94, true, true)};
    const std::vector<Card> withUnknown{v3d(), unknown};
    const DisplayChoice c = ok(chooseDisplay(withUnknown, r));
    EXPECT_EQ(unknown.connectors[c.connector].name, "HDMI-A-2");
    EXPECT_TRUE(unknown.connectors[c.connector].modes[c.mode].interlaced);
    EXPECT_EQ(unknown.crtcs[c.crtc].id, 83u);
    unknown.connectors[1].modes.clear();
    EXPECT_EQ(error(chooseDisplay({v3d(), unknown}, r)), "connector HDMI-A-2 on /dev/dri/card1 is unknown");

    r.connector = "HDMI-A-3";
    EXPECT_EQ(error(chooseDisplay(cards, r)), "no connector HDMI-A-3 on /dev/dri/card1 (it has HDMI-A-1, HDMI-A-2)");

    DisplayRequest byCard;
    byCard.card = "card1";
    EXPECT_EQ(ok(chooseDisplay(cards, byCard)).card, 1u);
    byCard.card = "/dev/dri/card1";
    EXPECT_EQ(ok(chooseDisplay(cards, byCard)).card, 1u);
    byCard.card = "card0";
    EXPECT_EQ(error(chooseDisplay(cards, byCard)), "/dev/dri/card0 has no mode-setting resources (a render-only GPU)");
    byCard.card = "card7";
    EXPECT_EQ(error(chooseDisplay(cards, byCard)), "no DRM device card7 (there are /dev/dri/card0, /dev/dri/card1)");
}

TEST(KmsChoice, OverlayPlaneByConfiguration) {
    const std::vector<Card> cards{v3d(), vc4()};
    DisplayRequest r;
    r.plane = PlaneRequest::Overlay;
    const DisplayChoice c = ok(chooseDisplay(cards, r));
    const Plane& p = cards[1].planes[c.plane];
    EXPECT_EQ(p.type, PlaneType::Overlay);
    EXPECT_EQ(p.id, 91u);  // the first overlay; any CRTC may use it
    EXPECT_EQ(p.possibleCrtcs, 0x3fu);
    EXPECT_EQ(cards[1].crtcs[c.crtc].id, 76u);
    EXPECT_EQ(c.format, kXrgb8888);
    EXPECT_EQ(c.modifiers, (std::vector<uint64_t>{kBroadcomTTiled, kLinear}));

    // virtio-gpu has none.
    EXPECT_EQ(error(chooseDisplay({virtioGpu()}, r)),
              "no overlay plane for connector Virtual-1 on /dev/dri/card0 scans out XR24 or AR24 "
              "(there is no overlay plane on its CRTCs)");
}

TEST(KmsChoice, ArgbWhenThePlaneHasNoXrgb) {
    Card card = virtioGpu();
    card.planes[0].formats = {kRgb565, kArgb8888};
    const DisplayChoice c = ok(chooseDisplay({card}, {}));
    EXPECT_EQ(c.format, kArgb8888);

    // On vc4 the modifiers are then AR24's.
    Card pi = vc4();
    pi.planes[3].formats.erase(pi.planes[3].formats.begin());  // plane 70 without XR24
    const DisplayChoice a = ok(chooseDisplay({pi}, {}));
    EXPECT_EQ(pi.planes[a.plane].id, 70u);
    EXPECT_EQ(a.format, kArgb8888);
    EXPECT_EQ(a.modifiers, (std::vector<uint64_t>{kBroadcomTTiled, kLinear}));
}

TEST(KmsChoice, NoCompatiblePlaneIsAnError) {
    Card card = virtioGpu();
    card.planes[0].formats = {kRgb565, kNv12};
    EXPECT_EQ(error(chooseDisplay({card}, {})),
              "no primary plane for connector Virtual-1 on /dev/dri/card0 scans out XR24 or AR24 "
              "(formats of plane 31: RG16, NV12)");

    // A primary plane of another CRTC does not help.
    Card other = virtioGpu();
    other.crtcs.push_back({40, false});
    other.planes[0].possibleCrtcs = 0x2;
    EXPECT_NE(error(chooseDisplay({other}, {})).find("there is no primary plane on its CRTCs"), std::string::npos);
}

TEST(KmsChoice, NoConnectedConnectorIsAnError) {
    Card card = virtioGpu();
    card.path = "/dev/dri/card1";
    card.connectors[0].status = ConnectorStatus::Disconnected;
    EXPECT_EQ(error(chooseDisplay({v3d(), card}, {})),
              "no connected display (/dev/dri/card0: render only; /dev/dri/card1: Virtual-1 disconnected)");
    EXPECT_EQ(error(chooseOnCard(card, {})), "no connected connector on /dev/dri/card1 (Virtual-1 disconnected)");
    EXPECT_EQ(error(chooseDisplay({}, {})), "no DRM devices (/dev/dri/card*)");

    Card vc = vc4();
    vc.connectors[0].status = ConnectorStatus::Disconnected;
    vc.connectors[0].modes.clear();
    EXPECT_EQ(error(chooseDisplay({v3d(), vc}, {})),
              "no connected display (/dev/dri/card0: render only; /dev/dri/card1: HDMI-A-1 disconnected, "
              "HDMI-A-2 disconnected)");
    // An "unknown" connector is not taken for a connected display unasked.
    vc.connectors[1].status = ConnectorStatus::Unknown;
    vc.connectors[1].modes = {mode(720, 480, 59.94, true, true)};
    EXPECT_EQ(error(chooseDisplay({vc}, {})),
              "no connected display (/dev/dri/card1: HDMI-A-1 disconnected, HDMI-A-2 unknown)");
}

TEST(KmsChoice, NoAtomicIsAnError) {
    Card card = virtioGpu();
    card.atomic = false;
    EXPECT_EQ(error(chooseDisplay({card}, {})), "/dev/dri/card0 does not support atomic mode setting");
}

TEST(KmsChoice, ParseModeRequest) {
    EXPECT_EQ(parseModeRequest("1920x1080"), (ModeRequest{1920, 1080, std::nullopt}));
    EXPECT_EQ(parseModeRequest("1280x720@50"), (ModeRequest{1280, 720, 50.0}));
    const auto r = parseModeRequest("1920x1080@59.94");
    ASSERT_TRUE(r && r->refreshHz);
    EXPECT_NEAR(*r->refreshHz, 59.94, 1e-9);
    for (const char* bad : {"", "1920", "1920x", "x1080", "1920x1080@", "1920x1080@0", "1920x1080@60Hz", "0x100",
                            "1920*1080", "1920x1080@6.0.0", "-5x5"})
        EXPECT_FALSE(parseModeRequest(bad)) << bad;
}

}  // namespace
}  // namespace keystone::drivers::kms
