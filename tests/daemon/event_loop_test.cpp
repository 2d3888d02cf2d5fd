// The sd-event wrappers: timers, deferred work, I/O and signals.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include "daemon/event_loop.hpp"
#include "drivers/unique_fd.hpp"

namespace keystone::daemon {
namespace {

TEST(EventLoop, TimerRearmsAndExits) {
    EventLoop loop;
    int fired = 0;
    Source timer;
    timer = loop.addTimer(loop.now() + 1000, [&](uint64_t) {
        if (++fired == 3) {
            loop.exit(7);
            return;
        }
        timer.setTime(loop.now() + 1000);
        timer.oneshot();
    });
    EXPECT_EQ(loop.run(), 7);
    EXPECT_EQ(fired, 3);
}

TEST(EventLoop, IoAndDefer) {
    EventLoop loop;
    int fds[2];
    ASSERT_EQ(::pipe(fds), 0);
    drivers::UniqueFd r(fds[0]), w(fds[1]);
    std::string got;
    Source io = loop.addIo(r.get(), 1 /* EPOLLIN */, [&](uint32_t) {
        char c;
        if (::read(r.get(), &c, 1) == 1) got += c;
        if (got == "ab") loop.exit(0);
    });
    Source defer = loop.addDefer([&] { ASSERT_EQ(::write(w.get(), "ab", 2), 2); });
    defer.oneshot();
    EXPECT_EQ(loop.run(), 0);
    EXPECT_EQ(got, "ab");
}

TEST(EventLoop, SignalArrivesAsAnEvent) {
    EventLoop loop;
    bool got = false;
    Source sig = loop.addSignal(SIGUSR1, [&] {
        got = true;
        loop.exit(0);
    });
    Source t = loop.addTimer(loop.now(), [&](uint64_t) { ::kill(::getpid(), SIGUSR1); });
    EXPECT_EQ(loop.run(), 0);
    EXPECT_TRUE(got);
}

TEST(EventLoop, CallbackExceptionsDoNotEscape) {
    EventLoop loop;
    Source bad = loop.addTimer(loop.now(), [](uint64_t) { throw std::runtime_error("boom"); });
    Source done = loop.addTimer(loop.now() + 5000, [&](uint64_t) { loop.exit(0); });
    EXPECT_EQ(loop.run(), 0);
}

}  // namespace
}  // namespace keystone::daemon
