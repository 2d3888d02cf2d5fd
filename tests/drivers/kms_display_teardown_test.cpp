// KmsDisplay's destructor with a flip in flight and another frame asked
// for: it waits for the flip, and must start no new frame (the paint
// callback belongs to an owner that is being destroyed). Skips without a
// usable DRM display; tests/vm/kms_virtio_gpu.sh runs it on virtio-gpu.
#include <gtest/gtest.h>

#ifdef KEYSTONE_HAVE_KMS
#include <memory>
#include <string>

#include "drivers/kms_choice.hpp"
#include "drivers/kms_device.hpp"
#include "drivers/kms_display.hpp"

namespace keystone::drivers::kms {
namespace {

TEST(KmsDisplayTeardown, StartsNoFrameWhileDestroyed) {
    if (cardPaths().empty()) GTEST_SKIP() << "no /dev/dri/card* on this machine";
    const ChoiceResult choice = chooseDisplay(describeCards(nullptr), {});
    if (const auto* e = std::get_if<ChoiceError>(&choice)) GTEST_SKIP() << "no usable display: " << e->message;
    bool destroying = false;
    int painted = 0, paintedWhileDestroying = 0;
    KmsDisplayOptions o;
    o.paint = [&](gl::Renderer& r, cv::Size size, bool fresh) {
        ++painted;
        if (destroying) ++paintedWhileDestroying;
        if (fresh) r.setContent(cv::Mat(size, CV_8UC3, cv::Scalar(0, 255, 0)));
    };
    auto display = std::make_unique<KmsDisplay>(std::move(o));
    if (!display->up()) GTEST_SKIP() << "the display could not be set up: " << display->problem();
    const int before = painted;
    display->requestFrame();  // drawn and committed: its flip is in flight
    ASSERT_EQ(painted, before + 1);
    display->requestFrame();  // remembered for the flip event
    ASSERT_EQ(painted, before + 1);
    ASSERT_TRUE(display->up()) << display->problem();
    destroying = true;
    display.reset();
    EXPECT_EQ(paintedWhileDestroying, 0) << "the destructor drew a new frame";
}

}  // namespace
}  // namespace keystone::drivers::kms
#endif
