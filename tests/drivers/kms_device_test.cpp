// The KMS device code against a real /dev/dri/card*: reading the
// description, the listing, and (where a display is connected and the card
// is free) a full atomic set-up with page flips. Skips where the machine has
// no DRM device (CI, containers); tests/vm runs it on virtio-gpu.
#include <gtest/gtest.h>

#include <cstdio>

#include "drivers/kms_choice.hpp"
#ifdef KEYSTONE_HAVE_KMS
#include <poll.h>

#include "drivers/kms_device.hpp"
#include "drivers/kms_display.hpp"
#endif

namespace keystone::drivers::kms {
namespace {

TEST(KmsListing, NoDevices) { EXPECT_EQ(formatListing({}), "no DRM devices\n"); }

TEST(KmsListing, ShowsConnectorsModesCrtcsAndPlanes) {
    Card c;
    c.path = "/dev/dri/card0";
    c.driver = "virtio_gpu";
    c.atomic = true;
    c.crtcs = {{34, true}};
    c.connectors = {{35, "Virtual-1", ConnectorStatus::Connected, {{"1280x800", 1280, 800, 59.91, true, false}}, {36}, 36}};
    c.planes = {{31, PlaneType::Primary, 0x1, {kXrgb8888}, false, {}}, {32, PlaneType::Cursor, 0x1, {kArgb8888}, false, {}}};
    Card render;
    render.path = "/dev/dri/card1";
    render.driver = "v3d";
    render.modesetting = false;
    EXPECT_EQ(formatListing({c, render}),
              "/dev/dri/card0 (virtio_gpu)\n"
              "  Connector 35 Virtual-1: connected\n"
              "    1280x800@59.91 preferred\n"
              "  CRTC 34 active\n"
              "  Plane 31 primary, CRTCs 34: XR24\n"
              "  Plane 32 cursor, CRTCs 34: AR24\n"
              "/dev/dri/card1 (v3d): no mode-setting resources (render only)\n");
}

TEST(KmsListing, PlanesOnSeveralCrtcsAndFormats) {
    Card c;
    c.path = "/dev/dri/card0";
    c.driver = "vc4";
    c.atomic = true;
    c.crtcs = {{70, false}, {80, true}, {90, false}};
    c.planes = {{40, PlaneType::Overlay, 0x5, {kXrgb8888, kArgb8888}, true, {}}, {41, PlaneType::Overlay, 0x0, {}, false, {}}};
    EXPECT_EQ(formatListing({c}),
              "/dev/dri/card0 (vc4)\n"
              "  CRTC 70\n"
              "  CRTC 80 active\n"
              "  CRTC 90\n"
              "  Plane 40 overlay, CRTCs 70,90, modifiers: XR24 AR24\n"
              "  Plane 41 overlay, CRTCs none:\n");
}

#ifdef KEYSTONE_HAVE_KMS
TEST(KmsDevice, DescribesTheRealCards) {
    const auto paths = cardPaths();
    if (paths.empty()) GTEST_SKIP() << "no /dev/dri/card* on this machine";
    std::vector<std::string> problems;
    const auto cards = describeCards(&problems);
    for (const auto& p : problems) std::printf("note: %s\n", p.c_str());
    ASSERT_FALSE(cards.empty()) << (problems.empty() ? "" : problems.front());
    for (const Card& card : cards) {
        if (!card.modesetting) continue;
        EXPECT_FALSE(card.crtcs.empty()) << card.path;
        bool primary = false;
        for (const Plane& p : card.planes) primary = primary || p.type == PlaneType::Primary;
        EXPECT_TRUE(primary) << card.path << ": universal planes should list a primary plane";
        for (const Connector& c : card.connectors) EXPECT_FALSE(c.name.empty());
    }
    std::printf("%s", formatListing(cards).c_str());
}

TEST(KmsDisplay, SetsTheModeAndFlips) {
    if (cardPaths().empty()) GTEST_SKIP() << "no /dev/dri/card* on this machine";
    const auto cards = describeCards(nullptr);
    if (std::holds_alternative<ChoiceError>(chooseDisplay(cards, {})))
        GTEST_SKIP() << "no usable display: " << std::get<ChoiceError>(chooseDisplay(cards, {})).message;
    std::vector<std::string> logs;
    KmsDisplayOptions o;
    o.log = [&](const std::string& l) { logs.push_back(l); };
    int painted = 0;
    o.paint = [&](gl::Renderer& r, cv::Size size, bool) {
        ++painted;
        r.setContent(cv::Mat(size, CV_8UC3, cv::Scalar(0, 0, 255)));
        r.setGreenFrame(8);
    };
    KmsDisplay display(o);
    if (!display.up()) GTEST_SKIP() << "the display could not be set up (another DRM master?): " << display.problem();
    const uint64_t first = display.framesShown();
    for (int i = 0; i < 10; ++i) {
        display.requestFrame();
        pollfd p{display.fd(), POLLIN, 0};
        ASSERT_EQ(poll(&p, 1, 1000), 1) << "no page-flip event within a second";
        display.handleEvents();
    }
    EXPECT_GE(display.framesShown(), first + 10);
    const cv::Mat shot = display.snapshot();
    ASSERT_EQ(shot.size(), display.size());
    EXPECT_EQ(shot.at<cv::Vec3b>(shot.rows / 2, shot.cols / 2), cv::Vec3b(0, 0, 255));
    EXPECT_EQ(shot.at<cv::Vec3b>(2, 2), cv::Vec3b(0, 255, 0));
    EXPECT_GT(painted, 10);
}
#endif

}  // namespace
}  // namespace keystone::drivers::kms
