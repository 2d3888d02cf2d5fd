// The daemon's state while its camera is away, run in-process with a camera
// that the test plugs in and pulls out: a pipe is its device (a byte written
// is a frame ready, the write end closed is the hang-up of an unplugged
// V4L2 node) and the factory throws DeviceLost while it is unplugged. The
// state is `no_camera` from the start without a camera and from the
// hang-up on, whatever a command asks meanwhile (a pause is kept for when
// the camera is back), and goes back to what the frames say when the camera
// returns.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <atomic>
#include <memory>
#include <mutex>
#include <thread>

#include "daemon/daemon.hpp"
#include "daemon/display.hpp"
#include "daemon/event_loop.hpp"
#include "daemon_test_util.hpp"
#include "drivers/frame_source.hpp"

namespace keystone::daemon {
namespace {

using nlohmann::json;
using testing::Client;
using testing::TempDir;

// One plugged-in camera: reads a byte per frame from `fd`.
class PipeCamera final : public drivers::FrameSource {
public:
    explicit PipeCamera(int fd) : fd_(fd) {}
    ~PipeCamera() override { ::close(fd_); }
    std::string describe() const override { return "pipe camera"; }
    int pollFd() const override { return fd_; }
    bool next(drivers::Frame* frame) override {
        char byte;
        const ssize_t n = ::read(fd_, &byte, 1);
        if (n == 0) throw drivers::DeviceLost("pipe camera: hung up");
        if (n < 0) return true;  // nothing yet (EAGAIN): no frame this time
        frame->image = cv::Mat(48, 64, CV_8UC3, cv::Scalar(90, 90, 90));
        frame->sequence = sequence_++;
        frame->timestamp = static_cast<double>(frame->sequence) / 30;
        return true;
    }

private:
    int fd_;
    uint64_t sequence_ = 0;
};

class NullDisplay final : public Display {
public:
    std::string describe() const override { return "null display"; }
    void show(const ProjectorFrame&) override {}
    cv::Mat snapshot() override { return {}; }
};

// The camera's socket, seen from the test: plug() makes a new device (the
// factory hands its read end to the daemon at the next reopen), frame()
// makes one frame ready, unplug() closes the write end.
class Rig {
public:
    ~Rig() { unplug(); }
    void plug() {
        std::lock_guard<std::mutex> lock(mutex_);
        int p[2];
        ASSERT_EQ(::pipe2(p, O_CLOEXEC | O_NONBLOCK), 0);
        pendingRead_ = p[0];
        write_ = p[1];
    }
    void unplug() {
        std::lock_guard<std::mutex> lock(mutex_);
        if (pendingRead_ >= 0) ::close(pendingRead_);
        if (write_ >= 0) ::close(write_);
        pendingRead_ = write_ = -1;
    }
    void frame() {
        std::lock_guard<std::mutex> lock(mutex_);
        if (write_ >= 0) {
            ASSERT_EQ(::write(write_, "f", 1), 1);
        }
    }
    // On the loop's thread, when the daemon opens its camera.
    std::unique_ptr<drivers::FrameSource> open() {
        std::lock_guard<std::mutex> lock(mutex_);
        if (pendingRead_ < 0) throw drivers::DeviceLost("pipe camera: not plugged in");
        const int fd = pendingRead_;
        pendingRead_ = -1;
        return std::make_unique<PipeCamera>(fd);
    }

private:
    std::mutex mutex_;
    int pendingRead_ = -1;
    int write_ = -1;
};

TEST(DaemonCameraAway, StateSaysNoCameraUntilItIsBack) {
    TempDir dir;
    Config config;
    config.path = "(test)";
    config.stateDirectory = dir.path() + "/state";
    config.controlGroup.clear();
    Rig rig;
    DaemonOptions options;
    options.socketPath = dir.path() + "/control.sock";
    options.sourceFactory = [&] { return rig.open(); };
    options.displayFactory = [] { return std::make_unique<NullDisplay>(); };

    // The daemon runs its loop on a thread of its own, so that the test can
    // wait for replies; an eventfd tells the loop to stop.
    const int stop = ::eventfd(0, EFD_CLOEXEC);
    ASSERT_GE(stop, 0);
    std::atomic<bool> started{false};
    std::string failure;
    std::thread loopThread([&] {
        try {
            EventLoop loop;
            Daemon daemon(loop, config, options);
            Source stopper = loop.addIo(stop, EPOLLIN, [&](uint32_t) { loop.exit(0); });
            started = true;
            loop.run();
        } catch (const std::exception& e) {
            failure = e.what();
            started = true;
        }
    });
    struct Join {
        int fd;
        std::thread& t;
        ~Join() {
            const uint64_t one = 1;
            (void)!::write(fd, &one, sizeof one);
            t.join();
            ::close(fd);
        }
    } join{stop, loopThread};
    const double until = testing::deadline(10);
    while (!started && testing::monotonicSeconds() < until) ::usleep(1000);
    ASSERT_TRUE(started && failure.empty()) << failure;

    Client client(options.socketPath);
    const auto status = [&] { return client.request({{"cmd", "status"}}); };
    // Polls status until `ok` holds, feeding a frame each time round.
    const auto waitFor = [&](const std::function<bool(const json&)>& ok) {
        json s;
        const double end = testing::deadline(10);
        while (testing::monotonicSeconds() < end) {
            rig.frame();
            s = status();
            if (ok(s)) break;
            ::usleep(5000);
        }
        return s;
    };

    // Started with no camera: waiting for it, the socket serving.
    json s = status();
    EXPECT_EQ(s.value("state", ""), "no_camera") << s.dump();
    EXPECT_EQ(s.value("source", ""), "none") << s.dump();
    EXPECT_NE(s.value("source_error", "").find("not plugged in"), std::string::npos) << s.dump();

    // Plugged in: frames, and the state is the frames' again.
    rig.plug();
    s = waitFor([](const json& j) { return j.value("frames_processed", 0) >= 3; });
    EXPECT_EQ(s.value("state", ""), "searching") << s.dump();
    EXPECT_EQ(s.value("source", ""), "pipe camera") << s.dump();

    // Pulled out: no_camera from the hang-up on, and a pause asked
    // meanwhile does not claim otherwise.
    rig.unplug();
    s = waitFor([](const json& j) { return j.value("state", "") != "searching"; });
    EXPECT_EQ(s.value("state", ""), "no_camera") << s.dump();
    const uint64_t framesBefore = s.value("frames_processed", uint64_t{0});
    s = waitFor([](const json& j) { return j.value("source", "") == "none"; });
    EXPECT_EQ(s.value("source", ""), "none") << s.dump();
    EXPECT_EQ(s.value("state", ""), "no_camera") << s.dump();
    json reply = client.request({{"cmd", "pause"}});
    EXPECT_EQ(reply.value("state", ""), "no_camera") << reply.dump();
    s = status();
    EXPECT_EQ(s.value("state", ""), "no_camera") << s.dump();
    EXPECT_EQ(s.value("paused", false), true) << s.dump();
    EXPECT_FALSE(s.contains("prewarp")) << s.dump();

    // Back: the pause asked while it was away holds; resumed, the frames
    // drive the state again.
    rig.plug();
    s = waitFor([](const json& j) { return j.value("state", "") != "no_camera"; });
    EXPECT_EQ(s.value("state", ""), "paused") << s.dump();
    EXPECT_EQ(s.value("source", ""), "pipe camera") << s.dump();
    reply = client.request({{"cmd", "resume"}});
    EXPECT_EQ(reply.value("state", ""), "searching") << reply.dump();
    s = waitFor([&](const json& j) { return j.value("frames_processed", uint64_t{0}) >= framesBefore + 3; });
    EXPECT_EQ(s.value("state", ""), "searching") << s.dump();
    EXPECT_GE(s.value("frames_processed", uint64_t{0}), framesBefore + 3) << s.dump();
}

}  // namespace
}  // namespace keystone::daemon
