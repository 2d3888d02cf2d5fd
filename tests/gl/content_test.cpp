// Content sources: test patterns, stills, video, live frames.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <stdexcept>
#include <thread>

#include "gl/content.hpp"
#include "gl/test_pattern.hpp"

namespace keystone::gl {
namespace {

using Clock = ContentSource::Clock;
using namespace std::chrono_literals;

std::filesystem::path tempDir(const char* name) {
    auto dir = std::filesystem::temp_directory_path() /
               (std::string("keystone_gl_") + name + "_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    return dir;
}

TEST(TestPattern, ColourBars) {
    const cv::Mat bars = makeTestPattern(TestPattern::ColourBars, cv::Size(700, 300));
    ASSERT_EQ(bars.type(), CV_8UC3);
    // Centres of the seven top bars: grey, yellow, cyan, green, magenta, red, blue.
    const cv::Vec3b expect[7] = {{191, 191, 191}, {0, 191, 191}, {191, 191, 0}, {0, 191, 0},
                                 {191, 0, 191},   {0, 0, 191},   {191, 0, 0}};
    for (int i = 0; i < 7; ++i) EXPECT_EQ(bars.at<cv::Vec3b>(50, 50 + 100 * i), expect[i]) << i;
    EXPECT_EQ(bars.at<cv::Vec3b>(280, 150), cv::Vec3b(255, 255, 255));  // the 100 % white patch
}

TEST(TestPattern, CheckerboardGridCrossesSolid) {
    const cv::Size size(160, 120);
    PatternOptions o;
    o.spacing = 20;
    const cv::Mat cb = makeTestPattern(TestPattern::Checkerboard, size, o);
    EXPECT_EQ(cb.at<cv::Vec3b>(5, 5), cv::Vec3b(0, 0, 0));
    EXPECT_EQ(cb.at<cv::Vec3b>(5, 25), cv::Vec3b(255, 255, 255));
    EXPECT_EQ(cb.at<cv::Vec3b>(25, 25), cv::Vec3b(0, 0, 0));

    const cv::Mat grid = makeTestPattern(TestPattern::Grid, size, o);
    EXPECT_EQ(grid.at<cv::Vec3b>(7, 40), cv::Vec3b(255, 255, 255));
    EXPECT_EQ(grid.at<cv::Vec3b>(7, 41), cv::Vec3b(0, 0, 0));
    EXPECT_EQ(grid.at<cv::Vec3b>(7, 159), cv::Vec3b(255, 255, 255));  // last column marked

    const cv::Mat crosses = makeTestPattern(TestPattern::Crosses, size, o);
    EXPECT_EQ(crosses.at<cv::Vec3b>(10, 10), cv::Vec3b(255, 255, 255));
    EXPECT_EQ(crosses.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));

    o.colour = cv::Scalar(1, 2, 3);
    const cv::Mat solid = makeTestPattern(TestPattern::Solid, size, o);
    EXPECT_EQ(cv::norm(solid, cv::Mat(size, CV_8UC3, cv::Scalar(1, 2, 3)), cv::NORM_INF), 0.0);

    EXPECT_THROW(parseTestPattern("plaid"), std::invalid_argument);
    EXPECT_THROW(makeTestPattern(TestPattern::Grid, cv::Size(0, 5)), std::invalid_argument);
}

TEST(ContentSource, StillOnceThenNothing) {
    auto src = makePatternSource(TestPattern::Grid, cv::Size(64, 48));
    const auto now = Clock::now();
    auto first = src->poll(now);
    ASSERT_TRUE(first);
    EXPECT_EQ(first->size(), cv::Size(64, 48));
    EXPECT_FALSE(src->poll(now + 1s));
    EXPECT_NE(src->describe().find("grid"), std::string::npos);
}

TEST(ContentSource, ImageFromFile) {
    const auto dir = tempDir("image");
    const std::string path = (dir / "img.png").string();
    const cv::Mat img = makeTestPattern(TestPattern::ColourBars, cv::Size(70, 30));
    ASSERT_TRUE(cv::imwrite(path, img));
    auto src = openContent(path, cv::Size(1, 1));
    auto frame = src->poll(Clock::now());
    ASSERT_TRUE(frame);
    EXPECT_EQ(cv::norm(*frame, img, cv::NORM_INF), 0.0);
    EXPECT_THROW(openContent((dir / "missing.png").string(), cv::Size(1, 1)), std::runtime_error);
    EXPECT_THROW(openContent("pattern:nope", cv::Size(8, 8)), std::invalid_argument);
    EXPECT_TRUE(openContent("pattern:bars", cv::Size(8, 8))->poll(Clock::now()));
    std::filesystem::remove_all(dir);
}

TEST(ContentSource, VideoPacesAndLoops) {
    const auto dir = tempDir("video");
    const std::string path = (dir / "clip.avi").string();
    const cv::Size size(64, 48);
    {
        cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, size);
        if (!writer.isOpened()) GTEST_SKIP() << "no MJPG video writer in this OpenCV";
        // Four frames of distinct flat brightness, robust to JPEG.
        for (int i = 0; i < 4; ++i) writer.write(cv::Mat(size, CV_8UC3, cv::Scalar::all(30 + 60 * i)));
    }
    VideoSource src(path);
    EXPECT_NEAR(src.frameRate(), 10.0, 1e-6);
    const auto t0 = Clock::now();
    auto brightness = [](const cv::Mat& m) { return cv::mean(m)[0]; };
    auto f0 = src.poll(t0);
    ASSERT_TRUE(f0);
    EXPECT_NEAR(brightness(*f0), 30, 6);
    EXPECT_FALSE(src.poll(t0 + 50ms));  // frame 1 is due at 100 ms
    auto f1 = src.poll(t0 + 110ms);
    ASSERT_TRUE(f1);
    EXPECT_NEAR(brightness(*f1), 90, 6);
    auto f3 = src.poll(t0 + 310ms);  // frame 2 skipped
    ASSERT_TRUE(f3);
    EXPECT_NEAR(brightness(*f3), 210, 6);
    auto f4 = src.poll(t0 + 410ms);  // past the end: loops to frame 0
    ASSERT_TRUE(f4);
    EXPECT_NEAR(brightness(*f4), 30, 6);
    EXPECT_THROW(VideoSource((dir / "missing.avi").string()), std::runtime_error);
    std::filesystem::remove_all(dir);
}

TEST(ContentSource, LiveFramesFromAnotherThread) {
    LiveSource live;
    EXPECT_FALSE(live.poll(Clock::now()));
    std::thread pusher([&] {
        live.push(cv::Mat(cv::Size(8, 8), CV_8UC3, cv::Scalar(1, 2, 3)));
        live.push(cv::Mat(cv::Size(8, 8), CV_8UC1, cv::Scalar(9)));  // latest wins, converted
    });
    pusher.join();
    auto f = live.poll(Clock::now());
    ASSERT_TRUE(f);
    EXPECT_EQ(f->type(), CV_8UC3);
    EXPECT_EQ(f->at<cv::Vec3b>(0, 0), cv::Vec3b(9, 9, 9));
    EXPECT_FALSE(live.poll(Clock::now()));
}

}  // namespace
}  // namespace keystone::gl
