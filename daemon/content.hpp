// What the projector shows inside the green frame: a test pattern, a still
// image or a video, always delivered at the configured content size.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <string>

#include "daemon/protocol.hpp"

namespace keystone::daemon {

// Test patterns for alignment: "checkerboard", "grid", "bars", "white",
// "black".
bool isPatternName(const std::string& name);
std::string patternList();  // "checkerboard, grid, ..." for messages
cv::Mat renderPattern(const std::string& name, int width, int height);

class Content {
public:
    // Opens the content: renders the pattern, reads and scales the image,
    // opens the video. Throws std::runtime_error naming the file on failure,
    // so a bad `content` command leaves the current content in place.
    Content(const ContentSpec& spec, int width, int height);

    const ContentSpec& spec() const { return spec_; }
    // The picture for this output frame (BGR8, content size). A video moves
    // on one frame per call and starts over at its end.
    const cv::Mat& frame();

private:
    ContentSpec spec_;
    cv::Size size_;
    cv::Mat still_;
    std::unique_ptr<cv::VideoCapture> video_;
};

}  // namespace keystone::daemon
