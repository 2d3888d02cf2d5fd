#include "drivers/camera_keys.hpp"

#include <algorithm>
#include <filesystem>
#include <opencv2/core.hpp>
#include <stdexcept>

#include "drivers/files.hpp"
#include "vision/calibration.hpp"

namespace keystone::drivers {

namespace {

const char* const kCameraKeys[] = {"camera_width", "camera_height", "camera_matrix", "camera_distortion"};

bool isCameraKey(const std::string& key) {
    for (const char* k : kCameraKeys)
        if (key == k) return true;
    return false;
}

// FileStorage has no node-to-node copy: matrices are read and written as
// cv::Mat, scalars and strings as themselves, maps and sequences member by
// member.
void copyNode(cv::FileStorage& out, const std::string& name, const cv::FileNode& node) {
    // FileStorage::write, not operator<<: inside a sequence the name is
    // empty, and operator<< would write it as a value of its own.
    if (node.isInt()) {
        out.write(name, static_cast<int>(node));
    } else if (node.isReal()) {
        out.write(name, static_cast<double>(node));
    } else if (node.isString()) {
        out.write(name, static_cast<std::string>(node));
    } else if (node.isMap() && !node["rows"].empty() && !node["cols"].empty() && !node["dt"].empty() &&
               !node["data"].empty()) {
        cv::Mat m;
        node >> m;
        out.write(name, m);
    } else if (node.isMap() || node.isSeq()) {
        out.startWriteStruct(name, node.isMap() ? cv::FileNode::MAP : cv::FileNode::SEQ);
        for (auto it = node.begin(); it != node.end(); ++it) {
            const cv::FileNode child = *it;
            copyNode(out, node.isMap() ? child.name() : std::string(), child);
        }
        out.endWriteStruct();
    }
}

// Every key of `existing` that `written` does not name, copied into `out`.
template <class Written>
void copyOtherKeys(cv::FileStorage& out, const std::string& existing, const std::string& path, Written written) {
    const auto first = existing.find_first_not_of(" \t\r\n");
    if (first == std::string::npos) return;
    // FileStorage recognises YAML in memory only by its "%YAML"
    // directive, which hand-written files often lack.
    const std::string yaml = existing.compare(first, 5, "%YAML") == 0 ? existing : "%YAML:1.0\n" + existing;
    cv::FileStorage in;
    try {
        in.open(yaml, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    } catch (const cv::Exception& e) {
        throw std::runtime_error(path + ": not a FileStorage YAML file (" + e.err + "); left unchanged");
    }
    if (!in.isOpened()) throw std::runtime_error(path + ": not a FileStorage YAML file; left unchanged");
    const cv::FileNode root = in.root();
    if (!root.isMap() && !root.isNone())
        throw std::runtime_error(path + ": the top level is not a map of keys; left unchanged");
    for (auto it = root.begin(); it != root.end(); ++it) {
        const cv::FileNode node = *it;
        if (!written(node.name())) copyNode(out, node.name(), node);
    }
}

void writeCamera(cv::FileStorage& out, const vision::CameraModel& camera) {
    out << "camera_width" << camera.width << "camera_height" << camera.height;
    cv::Mat K(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) K.at<double>(r, c) = camera.K(r, c);
    const auto& d = camera.distortion;
    out << "camera_matrix" << K << "camera_distortion" << cv::Mat(cv::Matx<double, 1, 5>(d.k1, d.k2, d.p1, d.p2, d.k3));
}

}  // namespace

std::string mergeCameraKeys(const std::string& existing, const std::string& path, const vision::CameraModel& camera) {
    cv::FileStorage out(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
    writeCamera(out, camera);
    copyOtherKeys(out, existing, path, isCameraKey);
    return out.releaseAndGetString();
}

std::string mergePairKeys(const std::string& existing, const std::string& path, const vision::ProCamPair& pair) {
    // The pair's keys as the calibration file has them, copied node by node.
    const cv::FileStorage in(vision::serializeCalibration(pair),
                             cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    cv::FileStorage out(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
    std::vector<std::string> written;
    const cv::FileNode root = in.root();
    for (auto it = root.begin(); it != root.end(); ++it) {
        const cv::FileNode node = *it;
        copyNode(out, node.name(), node);
        written.push_back(node.name());
    }
    copyOtherKeys(out, existing, path, [&written](const std::string& key) {
        return std::find(written.begin(), written.end(), key) != written.end();
    });
    return out.releaseAndGetString();
}

void savePairKeys(const std::string& path, const vision::ProCamPair& pair) {
    std::string existing;
    if (std::filesystem::exists(path)) existing = readFile(path);
    writeFileAtomic(path, mergePairKeys(existing, path, pair));
}

void saveCameraKeys(const std::string& path, const vision::CameraModel& camera) {
    std::string existing;
    if (std::filesystem::exists(path)) existing = readFile(path);
    writeFileAtomic(path, mergeCameraKeys(existing, path, camera));
}

}  // namespace keystone::drivers
