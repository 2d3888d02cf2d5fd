// What the projector shows, before the warp: test patterns, still images,
// looping video files, or frames pushed in from elsewhere, behind one
// interface the render loop polls once per output frame. Pure OpenCV.
#pragma once

#include <chrono>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "gl/test_pattern.hpp"

namespace keystone::gl {

class ContentSource {
public:
    using Clock = std::chrono::steady_clock;
    virtual ~ContentSource() = default;

    // A new BGR8 frame when one is due at `now`, else nullopt (the frame
    // returned before stays current). Never blocks on I/O beyond decoding
    // one video frame.
    virtual std::optional<cv::Mat> poll(Clock::time_point now) = 0;
    // For logs and status: "pattern bars 1280x720", "video clip.mp4 ...".
    virtual std::string describe() const = 0;
};

// One fixed frame (a test pattern or a still image), returned by the first
// poll() only.
class StillSource final : public ContentSource {
public:
    StillSource(cv::Mat bgr, std::string description);
    std::optional<cv::Mat> poll(Clock::time_point now) override;
    std::string describe() const override { return description_; }

private:
    cv::Mat frame_;
    std::string description_;
    bool sent_ = false;
};

std::unique_ptr<StillSource> makePatternSource(TestPattern pattern, cv::Size size,
                                               const PatternOptions& options = {});
// cv::imread as BGR; throws std::runtime_error naming the file when it
// cannot be read.
std::unique_ptr<StillSource> makeImageSource(const std::string& path);

// A video file at its own frame rate, looping at the end. Frames that fall
// due while the caller was late are skipped (grabbed, not decoded), so the
// video keeps its speed when the render loop stutters.
class VideoSource final : public ContentSource {
public:
    // Throws std::runtime_error when the file cannot be opened or has no
    // frame.
    explicit VideoSource(const std::string& path);
    std::optional<cv::Mat> poll(Clock::time_point now) override;
    std::string describe() const override;
    double frameRate() const { return fps_; }

private:
    bool readNext(cv::Mat& frame);
    bool rewind();

    std::string path_;
    cv::VideoCapture capture_;
    double fps_ = 30.0;
    std::optional<Clock::time_point> start_;
    long long shown_ = -1;  // index (since start, across loops) of the frame last returned
};

// Frames pushed from another thread (a network stream, the daemon's own
// overlay): poll() returns the latest pushed frame once. Thread-safe.
class LiveSource final : public ContentSource {
public:
    explicit LiveSource(std::string description = "live") : description_(std::move(description)) {}
    // Keeps a reference to `bgr` (cheap, no copy); the pusher must not
    // write into the Mat afterwards. Converts grey / BGRA to BGR.
    void push(const cv::Mat& bgr);
    std::optional<cv::Mat> poll(Clock::time_point now) override;
    std::string describe() const override { return description_; }

private:
    std::mutex mutex_;
    cv::Mat latest_;
    bool fresh_ = false;
    std::string description_;
};

// Opens a source from a spec: "pattern:NAME" (size `patternSize`),
// "image:PATH", "video:PATH", or a bare PATH (a video when the extension is
// one of mp4 mkv avi mov webm m4v, else an image). Throws on a bad spec.
std::unique_ptr<ContentSource> openContent(std::string_view spec, cv::Size patternSize);

}  // namespace keystone::gl
