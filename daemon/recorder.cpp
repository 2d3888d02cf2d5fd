#include "daemon/recorder.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <stdexcept>
#include <vector>

#include "daemon/dir_files.hpp"
#include "vision/calibration.hpp"

namespace keystone::daemon {

namespace {

std::string frameName(uint64_t index) {
    char name[32];
    std::snprintf(name, sizeof name, "%06llu.png", static_cast<unsigned long long>(index));
    return name;
}

}  // namespace

std::string encodePng(const cv::Mat& image, const std::string& label) {
    std::vector<uchar> bytes;
    bool ok = false;
    try {
        // Fast compression: a recording has a frame rate to keep up with.
        ok = cv::imencode(".png", image, bytes, {cv::IMWRITE_PNG_COMPRESSION, 1});
    } catch (const cv::Exception& e) {
        throw std::runtime_error("Failed to encode " + label + ": " + e.what());
    }
    if (!ok) throw std::runtime_error("Failed to encode " + label);
    return std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size());
}

void prepareSceneDirectory(int dir, const std::string& label, const vision::ProCamPair& pair,
                           const drivers::SceneInfo& scene) {
    if (!directoryIsEmpty(dir, label))
        throw std::runtime_error("Failed to record to " + label + ": not an empty directory");
    openSubdirectory(dir, "frames", label);
    writeAtAtomic(dir, "calibration.yml", vision::serializeCalibration(pair), label);
    cv::FileStorage fsw(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    fsw << "frame_rate" << scene.frameRate;
    fsw << "green_frame_px" << scene.greenFramePx;
    fsw << "content_width" << scene.contentWidth;
    fsw << "content_height" << scene.contentHeight;
    writeAtAtomic(dir, "scene.yml", fsw.releaseAndGetString(), label);
    syncDirectory(dir, label);
}

// Shared by the Recorder and the completions of its jobs, which may run
// after the Recorder is gone. Loop side only: jobs capture what they need.
struct Recorder::State {
    std::shared_ptr<drivers::UniqueFd> dir;
    drivers::UniqueFd frames;
    uint64_t next = 0;       // index of the next frame kept
    uint64_t written = 0;
    uint64_t dropped = 0;
    size_t inFlight = 0;
    bool stopped = false;
    std::optional<std::string> error;  // the first failed write
    OnError onError;
};

Recorder::Recorder(Worker& worker, std::shared_ptr<drivers::UniqueFd> dir, std::string label, size_t maxInFlight,
                   OnError onError)
    : worker_(worker), state_(std::make_shared<State>()), label_(std::move(label)), maxInFlight_(maxInFlight) {
    state_->frames = openSubdirectory(dir->get(), "frames", label_);
    state_->dir = std::move(dir);
    state_->onError = std::move(onError);
}

uint64_t Recorder::frames() const { return state_->written; }
uint64_t Recorder::dropped() const { return state_->dropped; }

void Recorder::addFrame(const cv::Mat& bgr) {
    State& s = *state_;
    if (s.stopped || s.error) return;
    if (s.inFlight >= maxInFlight_) {
        ++s.dropped;
        return;
    }
    const uint64_t index = s.next;
    const int framesFd = s.frames.get();
    const std::string label = label_ + "/frames/" + frameName(index);
    auto job = [state = state_, bgr, index, framesFd, label]() -> Worker::Completion {
        std::optional<std::string> error;
        try {
            writeAtAtomic(framesFd, frameName(index), encodePng(bgr, label), label, /*sync=*/false);
        } catch (const std::exception& e) {
            error = e.what();
        }
        return [state, error] {
            --state->inFlight;
            if (!error) {
                ++state->written;
                return;
            }
            if (state->error) return;
            state->error = error;
            if (!state->stopped && state->onError) state->onError(*error);
        };
    };
    if (!worker_.post(std::move(job))) {
        ++s.dropped;
        return;
    }
    ++s.next;
    ++s.inFlight;
}

void Recorder::stop(OnStopped done) {
    State& s = *state_;
    s.stopped = true;
    const int framesFd = s.frames.get();
    const std::string label = label_;
    // Behind every frame queued (the queue is first in, first out), and
    // past the queue's bound: a stop must not be refused.
    auto job = [state = state_, framesFd, label, done = std::move(done)]() -> Worker::Completion {
        std::optional<std::string> error;
        // syncfs covers the frame files themselves (and reports a write
        // that failed since: ENOSPC, EIO), fsync of the directory their
        // names.
        if (::syncfs(framesFd) != 0) error = "Failed to sync " + label + ": " + std::strerror(errno);
        else if (::fsync(framesFd) != 0) error = "Failed to fsync " + label + "/frames: " + std::strerror(errno);
        return [state, error, done] {
            const std::optional<std::string> first = state->error ? state->error : error;
            if (done) done(state->written, first);
        };
    };
    worker_.post(std::move(job), /*reserved=*/true);
}

void writeSnapshot(int dir, const std::string& label, const cv::Mat& camera, const cv::Mat& output,
                   const cv::Mat& second) {
    // Encoded first: a frame that cannot be encoded touches no file.
    const std::string cameraPng = encodePng(camera, label + "/camera.png");
    const std::string outputPng = output.empty() ? std::string() : encodePng(output, label + "/output.png");
    const std::string secondPng = second.empty() ? std::string() : encodePng(second, label + "/output.1.png");

    std::random_device rd;
    char tmpName[32];
    std::snprintf(tmpName, sizeof tmpName, ".snapshot-%08x", rd());
    if (::mkdirat(dir, tmpName, 0700) != 0)
        throw std::runtime_error("Failed to create " + label + "/" + tmpName + ": " + std::strerror(errno));
    auto cleanUp = [&] {
        ::unlinkat(dir, (std::string(tmpName) + "/camera.png").c_str(), 0);
        ::unlinkat(dir, (std::string(tmpName) + "/output.png").c_str(), 0);
        ::unlinkat(dir, (std::string(tmpName) + "/output.1.png").c_str(), 0);
        ::unlinkat(dir, tmpName, AT_REMOVEDIR);
    };
    try {
        drivers::UniqueFd tmp(::openat(dir, tmpName, O_RDONLY | O_DIRECTORY | O_CLOEXEC | O_NOFOLLOW));
        if (!tmp) throw std::runtime_error("Failed to open " + label + "/" + tmpName + ": " + std::strerror(errno));
        writeAtAtomic(tmp.get(), "camera.png", cameraPng, label);
        if (!output.empty()) writeAtAtomic(tmp.get(), "output.png", outputPng, label);
        if (!second.empty()) writeAtAtomic(tmp.get(), "output.1.png", secondPng, label);
        // Both files are whole on disk: now the renames, which on one file
        // system do not fail for want of space.
        auto move = [&](const char* name) {
            const std::string from = std::string(tmpName) + "/" + name;
            if (::renameat(dir, from.c_str(), dir, name) != 0)
                throw std::runtime_error("Failed to rename into " + label + "/" + name + ": " + std::strerror(errno));
        };
        move("camera.png");
        if (!output.empty()) move("output.png");
        else ::unlinkat(dir, "output.png", 0);
        if (!second.empty()) move("output.1.png");
        else ::unlinkat(dir, "output.1.png", 0);
    } catch (...) {
        cleanUp();
        throw;
    }
    cleanUp();
    syncDirectory(dir, label);
}

}  // namespace keystone::daemon
