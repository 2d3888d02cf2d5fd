// The KMS pipeline choice on descriptions of real devices, written from
// their `modetest` / drm_info listings:
//  - a Raspberry Pi 4 (6.1 kernel, vc4-kms-v3d): card0 is v3d, render only;
//    card1 is vc4 with HDMI-A-1, HDMI-A-2 and Composite-1 (status unknown:
//    the VEC has no hot-plug detect), one CRTC (pixel valve) per output, a
//    primary and a cursor plane per CRTC and 16 overlay planes any CRTC
//    can use, all with IN_FORMATS (linear and Broadcom T-tiled for RGB);
//  - a virtio-gpu (qemu -device virtio-gpu-pci): Virtual-1 with 1280x800
//    preferred, one CRTC, a primary plane scanning out XR24 only and a
//    cursor plane (AR24), no IN_FORMATS.
#include <gtest/gtest.h>

#include "drivers/kms_choice.hpp"

namespace keystone::drivers::kms {
namespace {

constexpr uint64_t kLinear = 0;
constexpr uint64_t kBroadcomTTiled = 0x0700000000000001ull;
constexpr uint32_t kRgb565 = fourcc('R', 'G', '1', '6');
constexpr uint32_t kNv12 = fourcc('N', 'V', '1', '2');

Mode mode(int w, int h, double hz, bool preferred = false, bool interlaced = false) {
    return {std::to_string(w) + "x" + std::to_string(h) + (interlaced ? "i" : ""), w, h, hz, preferred, interlaced};
}

Card v3d() {
    Card c;
    c.path = "/dev/dri/card0";
    c.driver = "v3d";
    c.modesetting = false;
    return c;
}

Card vc4() {
    Card c;
    c.path = "/dev/dri/card1";
    c.driver = "vc4";
    c.atomic = true;
    c.crtcs = {{95, true}, {103, false}, {111, false}};  // pixel valves: HDMI0, HDMI1, VEC
    c.encoders = {{94, 0x1, 95}, {102, 0x2, 0}, {110, 0x4, 0}};
    Connector hdmi1{32, "HDMI-A-1", ConnectorStatus::Connected,
                    {mode(1920, 1080, 60.0, true), mode(1920, 1080, 59.94), mode(1920, 1080, 50.0),
                     mode(3840, 2160, 30.0), mode(1280, 720, 60.0), mode(1280, 720, 50.0), mode(1280, 720, 59.94),
                     mode(720, 576, 50.0), mode(720, 480, 59.94), mode(640, 480, 60.0)},
                    {94},
                    94};
    Connector hdmi2{42, "HDMI-A-2", ConnectorStatus::Disconnected, {}, {102}, 0};
    Connector composite{52, "Composite-1", ConnectorStatus::Unknown, {mode(720, 480, 59.94, true, true)}, {110}, 0};
    c.connectors = {hdmi1, hdmi2, composite};

    const std::vector<uint32_t> formats{kXrgb8888, kArgb8888, fourcc('A', 'B', '2', '4'), fourcc('X', 'B', '2', '4'),
                                        kRgb565, fourcc('B', 'G', '1', '6'), kNv12, fourcc('Y', 'U', '1', '2')};
    auto plane = [&](uint32_t id, PlaneType type, uint32_t crtcs) {
        Plane p{id, type, crtcs, formats, true, {}};
        p.modifiers[kXrgb8888] = {kLinear, kBroadcomTTiled};
        p.modifiers[kArgb8888] = {kLinear, kBroadcomTTiled};
        p.modifiers[kNv12] = {kLinear, 0x0700000000000004ull /* SAND128 */};
        return p;
    };
    // Per CRTC a primary and a cursor plane (created with the CRTC), then
    // the overlay planes shared by all three.
    uint32_t id = 33;
    for (uint32_t crtc = 0; crtc < 3; ++crtc) {
        c.planes.push_back(plane(id++, PlaneType::Primary, 1u << crtc));
        c.planes.push_back(plane(id++, PlaneType::Cursor, 1u << crtc));
    }
    for (int i = 0; i < 16; ++i) c.planes.push_back(plane(id++, PlaneType::Overlay, 0x7));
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
    const Mode& m = card.connectors[c.connector].modes[c.mode];
    EXPECT_EQ(m.width, 1920);
    EXPECT_EQ(m.height, 1080);
    EXPECT_DOUBLE_EQ(m.refreshHz, 60.0);
    EXPECT_EQ(card.crtcs[c.crtc].id, 95u);  // the one already driving HDMI-A-1
    EXPECT_EQ(card.planes[c.plane].type, PlaneType::Primary);
    EXPECT_EQ(card.planes[c.plane].id, 33u);
    EXPECT_EQ(c.format, kXrgb8888);
    EXPECT_EQ(c.modifiers, (std::vector<uint64_t>{kLinear, kBroadcomTTiled}));
    EXPECT_EQ(describeChoice(cards, c), "/dev/dri/card1 HDMI-A-1 1920x1080@60.00 on CRTC 95, primary plane 33 XR24 (2 modifiers)");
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
    auto chosen = [&](const std::string& text) {
        DisplayRequest r;
        r.mode = parseModeRequest(text);
        EXPECT_TRUE(r.mode) << text;
        const DisplayChoice c = ok(chooseDisplay(cards, r));
        return cards[1].connectors[c.connector].modes[c.mode];
    };
    EXPECT_DOUBLE_EQ(chosen("1280x720@50").refreshHz, 50.0);
    EXPECT_DOUBLE_EQ(chosen("1280x720@59.94").refreshHz, 59.94);
    EXPECT_DOUBLE_EQ(chosen("1280x720@60").refreshHz, 60.0);  // 60.00 is nearer than 59.94
    EXPECT_DOUBLE_EQ(chosen("1280x720").refreshHz, 60.0);     // the highest refresh of that size
    EXPECT_DOUBLE_EQ(chosen("3840x2160").refreshHz, 30.0);
    EXPECT_EQ(chosen("720x576").height, 576);

    DisplayRequest bad;
    bad.mode = ModeRequest{1024, 768, 60.0};
    EXPECT_EQ(error(chooseDisplay(cards, bad)).rfind("connector HDMI-A-1 on /dev/dri/card1 has no mode 1024x768@60 "
                                                     "(modes: 1920x1080@60.00, 1920x1080@59.94",
                                                     0),
              0u)
        << error(chooseDisplay(cards, bad));
    bad.mode = ModeRequest{1280, 720, 30.0};  // the size exists, the rate does not
    EXPECT_NE(error(chooseDisplay(cards, bad)).find("has no mode 1280x720@30"), std::string::npos);
}

TEST(KmsChoice, DisconnectedConnectorsAreSkipped) {
    Card card = vc4();
    card.connectors[0].status = ConnectorStatus::Disconnected;
    card.connectors[0].modes.clear();
    card.connectors[1].status = ConnectorStatus::Connected;
    card.connectors[1].modes = {mode(1280, 720, 60.0, true)};
    const std::vector<Card> cards{v3d(), card};
    const DisplayChoice c = ok(chooseDisplay(cards, {}));
    EXPECT_EQ(card.connectors[c.connector].name, "HDMI-A-2");
    EXPECT_EQ(card.crtcs[c.crtc].id, 103u);  // HDMI1's pixel valve, not the busy one
    EXPECT_EQ(card.planes[c.plane].id, 35u);  // its own primary plane

    DisplayRequest r;
    r.connector = "HDMI-A-1";
    EXPECT_EQ(error(chooseDisplay(cards, r)), "connector HDMI-A-1 on /dev/dri/card1 is disconnected");
}

TEST(KmsChoice, ConfiguredConnectorAndCard) {
    const std::vector<Card> cards{v3d(), vc4()};
    DisplayRequest r;
    r.connector = "Composite-1";  // status unknown, accepted when asked for by name
    const DisplayChoice c = ok(chooseDisplay(cards, r));
    EXPECT_EQ(cards[1].connectors[c.connector].name, "Composite-1");
    EXPECT_TRUE(cards[1].connectors[c.connector].modes[c.mode].interlaced);
    EXPECT_EQ(cards[1].crtcs[c.crtc].id, 111u);

    r.connector = "HDMI-A-3";
    EXPECT_EQ(error(chooseDisplay(cards, r)),
              "no connector HDMI-A-3 on /dev/dri/card1 (it has HDMI-A-1, HDMI-A-2, Composite-1)");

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
    EXPECT_EQ(p.id, 39u);  // the first overlay; any CRTC may use it
    EXPECT_EQ(cards[1].crtcs[c.crtc].id, 95u);
    EXPECT_EQ(c.format, kXrgb8888);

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
    // Composite-1's "unknown" is not taken for a connected display unasked.
    EXPECT_EQ(error(chooseDisplay({vc}, {})).rfind("no connected display (/dev/dri/card1: HDMI-A-1 disconnected, "
                                                  "HDMI-A-2 disconnected, Composite-1 unknown)",
                                                  0),
              0u);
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
