#include "daemon/recorder.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <vector>

#include "drivers/calibration_store.hpp"
#include "drivers/files.hpp"
#include "drivers/unique_fd.hpp"

namespace keystone::daemon {

namespace fs = std::filesystem;

namespace {

std::vector<uchar> encodePng(const cv::Mat& image, const std::string& path) {
    std::vector<uchar> bytes;
    // Fast compression: recording runs on the frame path.
    if (!cv::imencode(".png", image, bytes, {cv::IMWRITE_PNG_COMPRESSION, 1}))
        throw std::runtime_error("Failed to encode " + path);
    return bytes;
}

void makeDirectories(const std::string& dir) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) throw std::runtime_error("Failed to create " + dir + ": " + ec.message());
}

}  // namespace

void writePngAtomic(const std::string& path, const cv::Mat& image) {
    const auto bytes = encodePng(image, path);
    drivers::writeFileAtomic(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

Recorder::Recorder(const std::string& dir, const vision::ProCamPair& pair, const drivers::SceneInfo& scene)
    : dir_(dir) {
    std::error_code ec;
    if (fs::exists(dir, ec) && !(fs::is_directory(dir, ec) && fs::is_empty(dir, ec)))
        throw std::runtime_error("Failed to record to " + dir + ": exists and is not an empty directory");
    makeDirectories(dir + "/frames");
    drivers::saveCalibrationFile(dir + "/calibration.yml", pair);
    cv::FileStorage fsw(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    fsw << "frame_rate" << scene.frameRate;
    fsw << "green_frame_px" << scene.greenFramePx;
    fsw << "content_width" << scene.contentWidth;
    fsw << "content_height" << scene.contentHeight;
    drivers::writeFileAtomic(dir + "/scene.yml", fsw.releaseAndGetString());
}

void Recorder::addFrame(const cv::Mat& bgr) {
    const std::string path = drivers::framePath(dir_, static_cast<int>(frames_));
    const auto bytes = encodePng(bgr, path);
    const std::string tmp = path + ".tmp";
    {
        drivers::UniqueFd fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
        if (!fd) throw std::runtime_error("Failed to create " + tmp + ": " + std::strerror(errno));
        size_t done = 0;
        while (done < bytes.size()) {
            const ssize_t n = ::write(fd.get(), bytes.data() + done, bytes.size() - done);
            if (n < 0 && errno == EINTR) continue;
            if (n < 0) {
                const int err = errno;
                ::unlink(tmp.c_str());
                throw std::runtime_error("Failed to write " + tmp + ": " + std::strerror(err));
            }
            done += static_cast<size_t>(n);
        }
    }
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
        const int err = errno;
        ::unlink(tmp.c_str());
        throw std::runtime_error("Failed to rename " + tmp + ": " + std::strerror(err));
    }
    ++frames_;
}

uint64_t Recorder::stop() {
    const std::string frames = dir_ + "/frames";
    drivers::UniqueFd dfd(::open(frames.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
    // syncfs covers the frame files themselves, fsync of the directory
    // their names.
    if (dfd) {
        ::syncfs(dfd.get());
        ::fsync(dfd.get());
    }
    return frames_;
}

void writeSnapshot(const std::string& dir, const cv::Mat& camera, const cv::Mat& output) {
    makeDirectories(dir);
    if (!camera.empty()) writePngAtomic(dir + "/camera.png", camera);
    if (!output.empty()) writePngAtomic(dir + "/output.png", output);
}

}  // namespace keystone::daemon
