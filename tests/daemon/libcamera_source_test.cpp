// The libcamera source: a camera that is not there is DeviceLost (waited
// for, like an unplugged V4L2 device); with a camera (vimc in the VM suite)
// it streams frames of the configured size, stamped and counted, and
// reports its controls.
#include <gtest/gtest.h>

#ifdef KEYSTONE_HAVE_LIBCAMERA
#include <poll.h>

#include "drivers/libcamera_source.hpp"

namespace keystone::drivers {
namespace {

TEST(LibcameraSource, MissingCameraIsDeviceLost) {
    LibcameraOptions o;
    o.id = "keystone/no such camera";
    try {
        LibcameraSource s(o);
        FAIL() << "opened a missing camera";
    } catch (const DeviceLost& e) {
        EXPECT_EQ(std::string(e.what()), "libcamera: no camera \"keystone/no such camera\"");
    }
}

TEST(LibcameraSource, StreamsFramesAndLocksAfterSettling) {
    LibcameraOptions o;
    o.width = 640;
    o.height = 480;
    o.controls.settleSeconds = 0.3;
    o.controls.projectorRefreshHz = 60;
    std::unique_ptr<LibcameraSource> source;
    try {
        source = std::make_unique<LibcameraSource>(o);
    } catch (const DeviceLost& e) {
        GTEST_SKIP() << e.what();
    }
    Frame frame;
    double first = -1, last = -1;
    int frames = 0;
    for (int i = 0; i < 400 && (frames < 10 || !source->report().value("locked", false)); ++i) {
        pollfd p{source->pollFd(), POLLIN, 0};
        ASSERT_GT(::poll(&p, 1, 5000), 0) << "no frame from " << source->describe();
        ASSERT_TRUE(source->next(&frame));
        if (frame.image.empty()) continue;
        EXPECT_EQ(frame.image.type(), CV_8UC3);
        EXPECT_EQ(frame.image.cols, source->width());
        EXPECT_EQ(frame.image.rows, source->height());
        EXPECT_EQ(frame.sequence, static_cast<uint64_t>(frames));
        if (first < 0) first = frame.timestamp;
        EXPECT_GT(frame.timestamp, last);  // the driver's times, increasing
        last = frame.timestamp;
        ++frames;
    }
    EXPECT_GE(frames, 10);
    const auto r = source->report();
    EXPECT_TRUE(r.value("locked", false)) << r.dump();
    EXPECT_GE(last - first, 0.3);
    std::printf("%s: %d frames in %.2f s; %s\n", source->describe().c_str(), frames, last - first, r.dump().c_str());
}

}  // namespace
}  // namespace keystone::drivers
#else
TEST(LibcameraSource, NotBuilt) { GTEST_SKIP() << "KEYSTONE_LIBCAMERA=OFF"; }
#endif
