#include "drivers/replay_source.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <stdexcept>

#include "drivers/files.hpp"
#include "vision/calibration.hpp"

namespace keystone::drivers {

namespace fs = std::filesystem;

namespace {

std::string formatNumber(double v) {
    char text[32];
    std::snprintf(text, sizeof text, "%g", v);
    return text;
}

}  // namespace

std::string framePath(const std::string& dir, int index) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d.png", index);
    return (fs::path(dir) / "frames" / name).string();
}

SceneInfo loadSceneInfo(const std::string& path) {
    const std::string text = readFile(path);
    cv::FileStorage fsr;
    try {
        fsr.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    } catch (const cv::Exception&) {
        throw std::runtime_error(path + ": not a YAML FileStorage document");
    }
    if (!fsr.isOpened()) throw std::runtime_error(path + ": not a YAML FileStorage document");
    // Each number within the range that makes sense where it is used (the
    // daemon's configuration allows the same): a frame rate of 2e7 would
    // make the frame period zero microseconds.
    auto number = [&](const char* key, double lo, double hi) {
        const cv::FileNode node = fsr[key];
        if (node.empty() || node.isNone()) throw std::runtime_error(path + ": " + key + ": missing");
        if (!node.isReal() && !node.isInt()) throw std::runtime_error(path + ": " + key + ": not a number");
        const double v = node.real();
        if (!std::isfinite(v)) throw std::runtime_error(path + ": " + key + ": not finite");
        if (v < lo || v > hi)
            throw std::runtime_error(path + ": " + key + ": must be between " + formatNumber(lo) + " and " +
                                     formatNumber(hi) + ", got " + formatNumber(v));
        return v;
    };
    auto integer = [&](const char* key, int lo, int hi) {
        const cv::FileNode node = fsr[key];
        if (node.empty() || node.isNone()) throw std::runtime_error(path + ": " + key + ": missing");
        if (!node.isInt()) throw std::runtime_error(path + ": " + key + ": not an integer");
        const int v = static_cast<int>(node);
        if (v < lo || v > hi)
            throw std::runtime_error(path + ": " + key + ": must be between " + std::to_string(lo) + " and " +
                                     std::to_string(hi) + ", got " + std::to_string(v));
        return v;
    };
    SceneInfo info;
    info.frameRate = number("frame_rate", kSceneLimits.minFrameRate, kSceneLimits.maxFrameRate);
    info.greenFramePx = integer("green_frame_px", 1, kSceneLimits.maxGreenFramePx);
    info.contentWidth = integer("content_width", kSceneLimits.minContentSize, kSceneLimits.maxContentSize);
    info.contentHeight = integer("content_height", kSceneLimits.minContentSize, kSceneLimits.maxContentSize);
    return info;
}

ReplaySource::ReplaySource(const std::string& dir) : dir_(dir) {
    if (!fs::is_directory(dir)) throw std::runtime_error(dir + ": not a directory");
    const std::string calibration = (fs::path(dir) / "calibration.yml").string();
    pair_ = vision::parseCalibration(readFile(calibration), calibration);
    scene_ = loadSceneInfo((fs::path(dir) / "scene.yml").string());
    const fs::path frames = fs::path(dir) / "frames";
    if (!fs::is_directory(frames)) throw std::runtime_error(frames.string() + ": not a directory");
    // Frames are numbered from 0 with no gap: a missing one is an error, not
    // a silent skip, since the trace's frame numbers must match the files.
    std::set<int> numbers;
    for (const auto& entry : fs::directory_iterator(frames)) {
        const std::string name = entry.path().filename().string();
        if (name.size() != 10 || name.substr(6) != ".png") continue;
        if (name.find_first_not_of("0123456789") != 6) continue;
        numbers.insert(std::stoi(name.substr(0, 6)));
    }
    if (numbers.empty()) throw std::runtime_error(frames.string() + ": no frames (expected 000000.png ...)");
    int expected = 0;
    for (int n : numbers) {
        if (n != expected) throw std::runtime_error(framePath(dir, expected) + ": missing frame");
        ++expected;
    }
    frameCount_ = expected;
}

bool ReplaySource::next(Frame* frame) {
    if (nextIndex_ >= frameCount_) return false;
    // Past this frame whatever comes of it: a frame that cannot be read is
    // reported (thrown) and the next call gives the one after it.
    const int index = nextIndex_++;
    const std::string path = framePath(dir_, index);
    cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
    if (image.empty()) throw std::runtime_error(path + ": cannot decode image");
    if (image.cols != pair_.camera.width || image.rows != pair_.camera.height)
        throw std::runtime_error(path + ": image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                                 ", calibration.yml says " + std::to_string(pair_.camera.width) + "x" +
                                 std::to_string(pair_.camera.height));
    frame->image = std::move(image);
    frame->sequence = static_cast<uint64_t>(index);
    frame->timestamp = index / scene_.frameRate;
    return true;
}

}  // namespace keystone::drivers
