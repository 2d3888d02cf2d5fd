// The worker (daemon/worker.hpp) on a real sd-event loop, and the snapshot
// writer it runs: bounded queue, completions back on the loop, queued jobs
// finished at shutdown, a snapshot that fails half-way leaves the old set.
#include "daemon/worker.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "daemon/recorder.hpp"
#include "daemon_test_util.hpp"

namespace keystone::daemon {
namespace {

TEST(Worker, CompletionsRunOnTheLoopAndTheQueueIsBounded) {
    EventLoop loop;
    Worker worker(loop, 2);
    std::atomic<bool> release{false};
    const auto loopThread = std::this_thread::get_id();
    int done = 0;
    auto blocking = [&]() -> Worker::Completion {
        while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(1));
        return [&] {
            EXPECT_EQ(std::this_thread::get_id(), loopThread);
            if (++done == 3) loop.exit(0);
        };
    };
    EXPECT_TRUE(worker.post(blocking));
    EXPECT_TRUE(worker.post(blocking));
    // Two waiting or running: a third is refused, a reserved one is not.
    EXPECT_FALSE(worker.post(blocking));
    EXPECT_TRUE(worker.post(blocking, /*reserved=*/true));
    EXPECT_EQ(worker.pending(), 3u);
    Source timeout = loop.addTimer(loop.now() + 10000000, [&](uint64_t) { loop.exit(1); });
    Source go = loop.addTimer(loop.now() + 20000, [&](uint64_t) { release = true; });
    EXPECT_EQ(loop.run(), 0);
    EXPECT_EQ(done, 3);
    EXPECT_EQ(worker.pending(), 0u);
}

TEST(Worker, QueuedJobsFinishWhenItIsDestroyed) {
    EventLoop loop;
    std::atomic<int> ran{0};
    {
        Worker worker(loop, 8);
        for (int i = 0; i < 5; ++i)
            worker.post([&]() -> Worker::Completion {
                std::this_thread::sleep_for(std::chrono::milliseconds(5));
                ++ran;
                return [] { FAIL() << "a completion ran after the worker was gone"; };
            });
    }
    EXPECT_EQ(ran, 5);
}

TEST(Worker, AJobThatThrowsIsLoggedAndTheWorkerGoesOn) {
    EventLoop loop;
    Worker worker(loop, 4);
    worker.post([]() -> Worker::Completion { throw std::runtime_error("boom"); });
    worker.post([&]() -> Worker::Completion { return [&] { loop.exit(7); }; });
    Source timeout = loop.addTimer(loop.now() + 10000000, [&](uint64_t) { loop.exit(1); });
    EXPECT_EQ(loop.run(), 7);
}

// The frame path hands frames over and never waits for the encoder: with
// the worker held up, addFrame() returns at once and drops what does not
// fit (counted), and stop() reports the frames kept after its sync.
TEST(Recorder, FramesAreDroppedNotWaitedForAndStopReportsAfterTheSync) {
    testing::TempDir dir;
    EventLoop loop;
    Worker worker(loop, 16);
    auto fd = std::make_shared<drivers::UniqueFd>(::open(dir.path().c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
    std::string error;
    Recorder recorder(worker, fd, dir.path(), 3, [&](const std::string& why) { error = why; });
    std::atomic<bool> release{false};
    worker.post([&]() -> Worker::Completion {
        while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(1));
        return {};
    });
    const cv::Mat frame(480, 640, CV_8UC3, cv::Scalar(1, 2, 3));
    for (int i = 0; i < 10; ++i) recorder.addFrame(frame);
    EXPECT_EQ(recorder.dropped(), 7u);
    EXPECT_EQ(recorder.frames(), 0u);
    uint64_t frames = 0;
    std::optional<std::string> stopError = std::string("not called");
    recorder.stop([&](uint64_t n, const std::optional<std::string>& e) {
        frames = n;
        stopError = e;
        loop.exit(0);
    });
    release = true;
    Source timeout = loop.addTimer(loop.now() + 20000000, [&](uint64_t) { loop.exit(1); });
    EXPECT_EQ(loop.run(), 0);
    EXPECT_EQ(frames, 3u);
    EXPECT_FALSE(stopError.has_value()) << *stopError;
    EXPECT_TRUE(error.empty()) << error;
    for (const char* name : {"000000.png", "000001.png", "000002.png"})
        EXPECT_FALSE(cv::imread(dir.path() + "/frames/" + name).empty()) << name;
    EXPECT_FALSE(std::filesystem::exists(dir.path() + "/frames/000003.png"));
}

// A frame that cannot be written (here: its directory is gone) stops the
// recording through the error callback, and stop() reports the error
// rather than success.
TEST(Recorder, AFailedWriteIsReportedByStop) {
    testing::TempDir dir;
    const std::string rec = dir.path() + "/rec";
    std::filesystem::create_directory(rec);
    EventLoop loop;
    Worker worker(loop, 16);
    auto fd = std::make_shared<drivers::UniqueFd>(::open(rec.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
    std::string why;
    Recorder recorder(worker, fd, rec, 3, [&](const std::string& w) { why = w; });
    std::filesystem::remove_all(rec);
    recorder.addFrame(cv::Mat(48, 64, CV_8UC3, cv::Scalar(1, 2, 3)));
    std::optional<std::string> stopError;
    uint64_t frames = 99;
    recorder.stop([&](uint64_t n, const std::optional<std::string>& e) {
        frames = n;
        stopError = e;
        loop.exit(0);
    });
    Source timeout = loop.addTimer(loop.now() + 20000000, [&](uint64_t) { loop.exit(1); });
    EXPECT_EQ(loop.run(), 0);
    EXPECT_EQ(frames, 0u);
    ASSERT_TRUE(stopError.has_value());
    EXPECT_NE(stopError->find("000000.png"), std::string::npos) << *stopError;
    EXPECT_TRUE(why.empty()) << "stopped already: no second stop asked for";
}

TEST(Snapshot, AFailureHalfWayLeavesThePreviousSetWhole) {
    testing::TempDir dir;
    drivers::UniqueFd fd(::open(dir.path().c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
    const cv::Mat camera1(24, 32, CV_8UC3, cv::Scalar(10, 20, 30));
    const cv::Mat output1(36, 64, CV_8UC3, cv::Scalar(40, 50, 60));
    writeSnapshot(fd.get(), dir.path(), camera1, output1);
    ASSERT_EQ(cv::imread(dir.path() + "/camera.png").at<cv::Vec3b>(0, 0), cv::Vec3b(10, 20, 30));

    // The second output cannot be encoded (PNG takes 1, 3 or 4 channels):
    // the camera frame of the new set must not replace the old one.
    const cv::Mat camera2(24, 32, CV_8UC3, cv::Scalar(99, 99, 99));
    const cv::Mat output2(36, 64, CV_8UC2, cv::Scalar(1, 2));
    EXPECT_THROW(writeSnapshot(fd.get(), dir.path(), camera2, output2), std::runtime_error);
    EXPECT_EQ(cv::imread(dir.path() + "/camera.png").at<cv::Vec3b>(0, 0), cv::Vec3b(10, 20, 30));
    EXPECT_EQ(cv::imread(dir.path() + "/output.png").at<cv::Vec3b>(0, 0), cv::Vec3b(40, 50, 60));
    // Nothing else is left behind (no temporary directory).
    int entries = 0;
    for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) ++entries;
    EXPECT_EQ(entries, 2);

    writeSnapshot(fd.get(), dir.path(), camera2, output1);
    EXPECT_EQ(cv::imread(dir.path() + "/camera.png").at<cv::Vec3b>(0, 0), cv::Vec3b(99, 99, 99));
}

}  // namespace
}  // namespace keystone::daemon
