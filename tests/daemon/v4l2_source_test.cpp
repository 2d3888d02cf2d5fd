// The V4L2 source against a real capture device, when there is one; the
// error path needs none.
#include <gtest/gtest.h>

#ifdef KEYSTONE_HAVE_V4L2
#include <poll.h>

#include "drivers/v4l2_source.hpp"

namespace keystone::drivers {
namespace {

TEST(V4l2Source, MissingDeviceNamesPathAndReason) {
    V4l2Options o;
    o.device = "/dev/video-keystone-none";
    try {
        V4l2Source s(o);
        FAIL() << "opened a missing device";
    } catch (const DeviceLost& e) {
        EXPECT_EQ(std::string(e.what()), "Failed to open /dev/video-keystone-none: No such file or directory");
    }
}

TEST(V4l2Source, CapturesAFrame) {
    const auto devices = listVideoDevices();
    if (devices.empty()) GTEST_SKIP() << "no /dev/video* device";
    V4l2Options o;
    o.device = devices.front();
    std::unique_ptr<V4l2Source> source;
    try {
        source = std::make_unique<V4l2Source>(o);
    } catch (const std::exception& e) {
        // /dev/video* can be a metadata or output node of the same camera.
        GTEST_SKIP() << e.what();
    }
    Frame frame;
    for (int i = 0; i < 50 && frame.image.empty(); ++i) {
        pollfd p{source->pollFd(), POLLIN, 0};
        ASSERT_GT(::poll(&p, 1, 2000), 0) << "no frame from " << o.device;
        ASSERT_TRUE(source->next(&frame));
    }
    ASSERT_FALSE(frame.image.empty());
    EXPECT_EQ(frame.image.type(), CV_8UC3);
    EXPECT_EQ(frame.image.cols, source->width());
    EXPECT_EQ(frame.image.rows, source->height());
}

}  // namespace
}  // namespace keystone::drivers
#else
TEST(V4l2Source, NotBuilt) { GTEST_SKIP() << "KEYSTONE_V4L2=OFF"; }
#endif
