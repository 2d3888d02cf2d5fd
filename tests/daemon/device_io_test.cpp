// DeviceIo (daemon/device_io.hpp): the io source of a device that is closed
// and opened again follows the new file even when it gets the old number.
// Pipes stand in for the device: what matters is epoll's view of a closed
// file, which is the same for every kind of file.
#include <gtest/gtest.h>
#include <sys/epoll.h>
#include <unistd.h>

#include <memory>

#include "daemon/device_io.hpp"
#include "daemon/event_loop.hpp"
#include "drivers/unique_fd.hpp"

namespace keystone::daemon {
namespace {

using drivers::UniqueFd;

struct Pipe {
    UniqueFd r, w;
    Pipe() {
        int fds[2];
        if (::pipe(fds) == 0) {
            r.reset(fds[0]);
            w.reset(fds[1]);
        }
    }
};

TEST(DeviceIo, FollowsADeviceReopenedUnderTheSameNumber) {
    EventLoop loop;
    auto device = std::make_unique<Pipe>();
    ASSERT_TRUE(device->r);
    const int number = device->r.get();
    int reads = 0;
    DeviceIo io(loop, EPOLLIN, [&](uint32_t) {
        char c;
        if (::read(device->r.get(), &c, 1) == 1) ++reads;
    });
    EXPECT_TRUE(io.follow(number, 1));
    ASSERT_EQ(::write(device->w.get(), "a", 1), 1);

    // Once the first byte is read: closed and opened again, as KmsDisplay
    // does after a lost master, the new file taking the freed number; then
    // the same file followed again, which keeps the source.
    bool reopened = false, kept = false;
    Source step;
    step = loop.addTimer(loop.now(), [&](uint64_t now) {
        if (reads == 1 && !reopened) {
            device = std::make_unique<Pipe>();
            if (device->r.get() != number) {
                ASSERT_EQ(::dup2(device->r.get(), number), number);
                device->r.reset(number);
            }
            reopened = io.follow(number, 2);
            ASSERT_EQ(::write(device->w.get(), "b", 1), 1);
        } else if (reads == 2 && !kept) {
            kept = !io.follow(number, 2);
            ASSERT_EQ(::write(device->w.get(), "c", 1), 1);
        } else if (reads == 3) {
            loop.exit(0);
            return;
        }
        step.setTime(now + 1000);
        step.oneshot();
    });
    Source timeout = loop.addTimer(loop.now() + 2000000, [&](uint64_t) { loop.exit(1); });
    loop.run();
    EXPECT_TRUE(reopened);
    EXPECT_TRUE(kept);
    EXPECT_EQ(reads, 3) << "an event of the reopened device was never read";
}

TEST(DeviceIo, NoDeviceNoSource) {
    EventLoop loop;
    DeviceIo io(loop, EPOLLIN, [](uint32_t) {});
    EXPECT_FALSE(io.follow(-1, 0));
    EXPECT_FALSE(io.watching());
    Pipe p;
    EXPECT_TRUE(io.follow(p.r.get(), 1));
    EXPECT_TRUE(io.watching());
    EXPECT_TRUE(io.follow(-1, 1));
    EXPECT_FALSE(io.watching());
}

}  // namespace
}  // namespace keystone::daemon
