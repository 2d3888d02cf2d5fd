// What the projector shows inside the green frame: a test pattern, a still
// image or a video, always delivered at the configured content size.
#pragma once

#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <thread>

#include "daemon/capture_input.hpp"
#include "daemon/protocol.hpp"

namespace keystone::daemon {

// Test patterns for alignment: "checkerboard", "grid", "bars", "white",
// "black".
bool isPatternName(const std::string& name);
std::string patternList();  // "checkerboard, grid, ..." for messages
cv::Mat renderPattern(const std::string& name, int width, int height);

// Decodes a video ahead on a thread of its own, a few frames fitted to the
// content size, so the loop only takes a ready frame and never waits on the
// codec. The video starts over at its end.
class VideoDecoder {
public:
    // Takes the opened capture; `first` is the frame already read from it.
    VideoDecoder(std::unique_ptr<cv::VideoCapture> video, cv::Size size, size_t ahead = 3);
    ~VideoDecoder();
    VideoDecoder(const VideoDecoder&) = delete;
    VideoDecoder& operator=(const VideoDecoder&) = delete;

    // The next decoded frame, if one is ready; never blocks on decoding.
    bool next(cv::Mat* frame);

private:
    void run();

    std::unique_ptr<cv::VideoCapture> video_;
    cv::Size size_;
    size_t ahead_;
    std::mutex mutex_;
    std::condition_variable space_;
    std::deque<cv::Mat> ready_;
    bool stopping_ = false;
    std::thread thread_;
};

class Content {
public:
    // Opens the content: renders the pattern, reads and scales the image,
    // opens the video. Throws std::runtime_error naming the file on failure,
    // so a bad `content` command leaves the current content in place.
    // Opening a file blocks: the daemon does it on its worker. A capture
    // device is `captureFd` (taken over), or the path spec.value when it is
    // -1; its frames reach `gpu` (the display's) without a copy where they
    // can (daemon/capture_input.hpp).
    Content(const ContentSpec& spec, int width, int height, int captureFd = -1, const drivers::ContentGpu& gpu = {});

    const ContentSpec& spec() const { return spec_; }
    // The file it was opened from has been renamed to `path`.
    void moved(const std::string& path) { spec_.value = path; }
    // The picture for this output frame (BGR8, content size). A video moves
    // on by the frame decoded ahead, when one is ready, else shows its last
    // frame again; it starts over at its end.
    const cv::Mat& frame();
    // The live input, for capture content; nullptr otherwise. Its fd is
    // watched on the daemon's loop, which hands it the device's events.
    CaptureInput* capture() const { return capture_.get(); }
    // Capture content on a dma-buf path: its newest frame, which the
    // display samples in place (frame() is then black); nullptr otherwise.
    std::shared_ptr<const drivers::CapturedBuffer> buffer() const {
        return capture_ ? capture_->buffer() : nullptr;
    }

private:
    ContentSpec spec_;
    cv::Size size_;
    cv::Mat still_;
    std::unique_ptr<VideoDecoder> video_;
    std::unique_ptr<CaptureInput> capture_;
};

// status's and the content reply's "content": kind, value, size, the
// client's name for a passed file, and the capture's figures.
nlohmann::json contentJson(const Content& c, const std::string& name, int width, int height);

}  // namespace keystone::daemon
