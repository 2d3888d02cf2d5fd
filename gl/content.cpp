#include "gl/content.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "gl/renderer.hpp"

namespace keystone::gl {

StillSource::StillSource(cv::Mat bgr, std::string description)
    : frame_(detail::contentToBgr8(bgr)), description_(std::move(description)) {
    if (frame_.empty()) throw std::invalid_argument("still content must not be empty");
}

std::optional<cv::Mat> StillSource::poll(Clock::time_point) {
    if (sent_) return std::nullopt;
    sent_ = true;
    return frame_;
}

std::unique_ptr<StillSource> makePatternSource(TestPattern pattern, cv::Size size, const PatternOptions& options) {
    static const char* const names[] = {"bars", "grid", "crosses", "checkerboard", "solid"};
    return std::make_unique<StillSource>(makeTestPattern(pattern, size, options),
                                         std::string("pattern ") + names[static_cast<int>(pattern)] + " " +
                                             std::to_string(size.width) + "x" + std::to_string(size.height));
}

std::unique_ptr<StillSource> makeImageSource(const std::string& path) {
    cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
    if (img.empty()) throw std::runtime_error("Failed to read image " + path);
    return std::make_unique<StillSource>(img, "image " + path);
}

VideoSource::VideoSource(const std::string& path) : path_(path) {
    if (!capture_.open(path)) throw std::runtime_error("Failed to open video " + path);
    const double fps = capture_.get(cv::CAP_PROP_FPS);
    // Containers without a rate (or with nonsense) play at 30 fps.
    if (std::isfinite(fps) && fps > 0.5 && fps < 1000.0) fps_ = fps;
    cv::Mat probe;
    if (!capture_.read(probe) || probe.empty()) throw std::runtime_error("Video " + path + " has no frames");
    if (!rewind()) throw std::runtime_error("Failed to seek to the start of video " + path);
}

bool VideoSource::rewind() {
    if (capture_.set(cv::CAP_PROP_POS_FRAMES, 0)) return true;
    capture_.release();  // some backends cannot seek: reopen instead
    return capture_.open(path_);
}

bool VideoSource::readNext(cv::Mat& frame) {
    if (capture_.read(frame) && !frame.empty()) return true;
    return rewind() && capture_.read(frame) && !frame.empty();
}

std::optional<cv::Mat> VideoSource::poll(Clock::time_point now) {
    if (!start_) start_ = now;
    const double elapsed = std::chrono::duration<double>(now - *start_).count();
    const auto due = static_cast<long long>(std::floor(elapsed * fps_));
    if (due <= shown_) return std::nullopt;
    // Skip the frames missed, without decoding them.
    for (long long i = shown_ + 1; i < due; ++i)
        if (!capture_.grab()) rewind();
    cv::Mat frame;
    if (!readNext(frame)) return std::nullopt;  // a decode error: keep showing the last frame
    shown_ = due;
    return detail::contentToBgr8(frame);
}

std::string VideoSource::describe() const {
    return "video " + path_ + " @ " + std::to_string(fps_) + " fps";
}

void LiveSource::push(const cv::Mat& bgr) {
    cv::Mat frame = bgr.type() == CV_8UC3 ? bgr : detail::contentToBgr8(bgr);
    std::lock_guard lock(mutex_);
    latest_ = frame;
    fresh_ = !latest_.empty();
}

std::optional<cv::Mat> LiveSource::poll(Clock::time_point) {
    std::lock_guard lock(mutex_);
    if (!fresh_) return std::nullopt;
    fresh_ = false;
    return latest_;
}

std::unique_ptr<ContentSource> openContent(std::string_view spec, cv::Size patternSize) {
    auto rest = [&](std::string_view prefix) { return std::string(spec.substr(prefix.size())); };
    if (spec.starts_with("pattern:")) return makePatternSource(parseTestPattern(rest("pattern:")), patternSize);
    if (spec.starts_with("image:")) return makeImageSource(rest("image:"));
    if (spec.starts_with("video:")) return std::make_unique<VideoSource>(rest("video:"));
    if (spec.empty()) throw std::invalid_argument("empty content spec");
    std::string ext = std::filesystem::path(std::string(spec)).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    for (const char* v : {".mp4", ".mkv", ".avi", ".mov", ".webm", ".m4v"})
        if (ext == v) return std::make_unique<VideoSource>(std::string(spec));
    return makeImageSource(std::string(spec));
}

}  // namespace keystone::gl
