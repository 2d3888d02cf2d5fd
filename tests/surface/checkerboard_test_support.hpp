// Helpers of the checkerboard tests: rendering a hard case with its truth,
// comparing a detection to it, finding OpenCV's sample photographs.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "sim/checkerboard_cases.hpp"
#include "vision/surface/checkerboard.hpp"

namespace keystone::test {

struct RenderedBoard {
    cv::Mat image;
    std::vector<cv::Point2d> truth;  // camera px, pattern order
    bool allVisible = true;
};

inline RenderedBoard renderBoard(const sim::CheckerboardCapture& capture, cv::Size inner, uint64_t seed = 7) {
    const auto& proj = capture.scene().projectors.front().model;
    const auto pattern = vision::surface::makeCheckerboardPattern({proj.width, proj.height}, inner);
    RenderedBoard r;
    std::vector<cv::Mat> images(capture.scene().projectors.size());
    images.front() = pattern.image;
    r.image = capture.render(images, seed);
    for (const auto& t : capture.projectorToCamera(0, pattern.corners)) {
        if (!t) r.allVisible = false;
        r.truth.push_back(t ? *t : cv::Point2d(-1, -1));
    }
    return r;
}

struct Comparison {
    bool labelsRight = false;  // every corner within 1 px of its own truth
    double rms = 1e9;          // px
    double worst = 1e9;        // px
};

inline Comparison compare(const std::vector<cv::Point2d>& found, const std::vector<cv::Point2d>& truth) {
    Comparison c;
    if (found.size() != truth.size() || found.empty()) return c;
    double sum = 0, worst = 0;
    for (size_t i = 0; i < found.size(); ++i) {
        const double e = cv::norm(found[i] - truth[i]);
        sum += e * e;
        worst = std::max(worst, e);
    }
    c.rms = std::sqrt(sum / static_cast<double>(found.size()));
    c.worst = worst;
    c.labelsRight = worst < 1.0;
    return c;
}

// OpenCV's sample photographs of a 9x6 board, where Debian's opencv-doc
// package puts them; empty when the package is absent.
inline std::vector<std::filesystem::path> opencvSamplePhotos() {
    const std::filesystem::path dir = "/usr/share/doc/opencv-doc/examples/data";
    std::vector<std::filesystem::path> out;
    for (const char* side : {"left", "right"})
        for (int i = 1; i <= 14; ++i) {
            char name[32];
            std::snprintf(name, sizeof name, "%s%02d.jpg", side, i);
            if (std::filesystem::exists(dir / name)) out.push_back(dir / name);
        }
    return out;
}

}  // namespace keystone::test
