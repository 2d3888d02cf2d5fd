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
    auto number = [&](const char* key) {
        const cv::FileNode node = fsr[key];
        if (node.empty() || node.isNone()) throw std::runtime_error(path + ": " + key + ": missing");
        if (!node.isReal() && !node.isInt()) throw std::runtime_error(path + ": " + key + ": not a number");
        const double v = node.real();
        if (!std::isfinite(v)) throw std::runtime_error(path + ": " + key + ": not finite");
        return v;
    };
    auto integer = [&](const char* key, int minimum) {
        const cv::FileNode node = fsr[key];
        if (node.empty() || node.isNone()) throw std::runtime_error(path + ": " + key + ": missing");
        if (!node.isInt()) throw std::runtime_error(path + ": " + key + ": not an integer");
        const int v = static_cast<int>(node);
        if (v < minimum) throw std::runtime_error(path + ": " + key + ": must be at least " + std::to_string(minimum));
        return v;
    };
    SceneInfo info;
    info.frameRate = number("frame_rate");
    if (!(info.frameRate > 0)) throw std::runtime_error(path + ": frame_rate: must be positive");
    info.greenFramePx = integer("green_frame_px", 1);
    info.contentWidth = integer("content_width", 1);
    info.contentHeight = integer("content_height", 1);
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
    const std::string path = framePath(dir_, nextIndex_);
    cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
    if (image.empty()) throw std::runtime_error(path + ": cannot decode image");
    if (image.cols != pair_.camera.width || image.rows != pair_.camera.height)
        throw std::runtime_error(path + ": image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                                 ", calibration.yml says " + std::to_string(pair_.camera.width) + "x" +
                                 std::to_string(pair_.camera.height));
    frame->image = std::move(image);
    frame->sequence = static_cast<uint64_t>(nextIndex_);
    frame->timestamp = nextIndex_ / scene_.frameRate;
    ++nextIndex_;
    return true;
}

}  // namespace keystone::drivers
