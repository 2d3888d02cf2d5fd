// The daemon's frame path when things fail mid-stream, run in-process with
// a frame source and a display that fail on cue: a source whose next()
// throws now and then is tried again, not ended; an exception out of the
// processing of one frame (here the display's) does not stop the clock.
// Only the source saying it has no more frames ends it.
#include <gtest/gtest.h>
#include <unistd.h>

#include <memory>
#include <set>
#include <stdexcept>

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

struct Counts {
    int nextCalls = 0;
    int framesGiven = 0;
    int shows = 0;
};

// Frames 0..frames-1 of a small grey picture; next() calls listed in
// `throwAt` throw instead (the frame is not lost: the call after gives it).
class FlakySource final : public drivers::FrameSource {
public:
    FlakySource(Counts& counts, int frames, std::set<int> throwAt)
        : counts_(counts), frames_(frames), throwAt_(std::move(throwAt)) {}
    std::string describe() const override { return "flaky test source"; }
    bool next(drivers::Frame* frame) override {
        const int call = counts_.nextCalls++;
        if (throwAt_.count(call)) throw std::runtime_error("transient read error at call " + std::to_string(call));
        if (counts_.framesGiven >= frames_) return false;
        frame->image = cv::Mat(48, 64, CV_8UC3, cv::Scalar(90, 90, 90));
        frame->sequence = static_cast<uint64_t>(counts_.framesGiven++);
        frame->timestamp = static_cast<double>(frame->sequence) / 240;
        return true;
    }

private:
    Counts& counts_;
    int frames_;
    std::set<int> throwAt_;
};

// A display whose show() throws for the calls listed: an exception out of
// processFrame, whatever its cause.
class FailingDisplay final : public Display {
public:
    FailingDisplay(Counts& counts, std::set<int> throwAt) : counts_(counts), throwAt_(std::move(throwAt)) {}
    std::string describe() const override { return "failing test display"; }
    void show(const ProjectorFrame&) override {
        const int call = counts_.shows++;
        if (throwAt_.count(call)) throw std::runtime_error("render failed at show " + std::to_string(call));
    }
    cv::Mat snapshot() override { return {}; }

private:
    Counts& counts_;
    std::set<int> throwAt_;
};

TEST(DaemonFrameFaults, TransientErrorsAreCountedAndTheClockGoesOn) {
    TempDir dir;
    Config config;
    config.path = "(test)";
    config.stateDirectory = dir.path() + "/state";
    config.frameRate = 240;
    config.controlGroup.clear();
    Counts counts;
    constexpr int kFrames = 30;
    DaemonOptions options;
    options.socketPath = dir.path() + "/control.sock";
    options.sourceFactory = [&] {
        return std::make_unique<FlakySource>(counts, kFrames, std::set<int>{3, 4, 5, 20});
    };
    options.displayFactory = [&] { return std::make_unique<FailingDisplay>(counts, std::set<int>{8, 9}); };

    EventLoop loop;
    Daemon daemon(loop, config, options);
    Client client;
    // Once the source has said it is done (one call past the last frame):
    // a status request, answered by the loop, read after it.
    int doneAt = -1;
    Source watch;
    watch = loop.addTimer(loop.now(), [&](uint64_t now) {
        if (doneAt < 0 && counts.framesGiven == kFrames && counts.nextCalls > kFrames + 4) {
            doneAt = counts.nextCalls;
            ASSERT_TRUE(client.connect(options.socketPath));
            ASSERT_TRUE(client.sendRaw("{\"cmd\": \"status\"}\n"));
            // Time for a few more ticks, had the clock not stopped.
            watch.setTime(now + 100000);
            watch.oneshot();
            return;
        }
        if (doneAt >= 0) {
            loop.exit(0);
            return;
        }
        watch.setTime(now + 2000);
        watch.oneshot();
    });
    Source timeout = loop.addTimer(loop.now() + 10000000 * static_cast<uint64_t>(testing::patience()),
                                   [&](uint64_t) { loop.exit(1); });
    EXPECT_EQ(loop.run(), 0) << "the source was not read to its end: " << counts.nextCalls << " next() calls, "
                             << counts.framesGiven << " frames, " << counts.shows << " shown";
    // Every frame given was processed and shown, the two that failed to
    // show included; four next() calls threw, one said "no more"; then no
    // more calls.
    EXPECT_EQ(counts.framesGiven, kFrames);
    EXPECT_EQ(counts.shows, kFrames);
    EXPECT_EQ(counts.nextCalls, kFrames + 4 + 1);
    EXPECT_EQ(doneAt, counts.nextCalls);
    std::string line;
    ASSERT_TRUE(client.readLine(&line, 1));
    const json s = json::parse(line);
    EXPECT_EQ(s.value("frames_processed", 0), kFrames - 2) << s.dump();
    EXPECT_EQ(s.value("source_ended", false), true) << s.dump();
    ASSERT_TRUE(s.contains("frame_errors")) << s.dump();
    EXPECT_EQ(s["frame_errors"].value("count", 0), 6) << s.dump();
}

}  // namespace
}  // namespace keystone::daemon
