#include "vision/recording_reader.hpp"

#include <cmath>

#include "vision/calibration.hpp"

namespace keystone::vision {

namespace {

std::string rangeText(double lo, double hi) {
    return "out of range (" + std::to_string(lo) + " .. " + std::to_string(hi) + ")";
}

}  // namespace

void writeRecordedCamera(cv::FileStorage& fs, const CameraModel& camera) {
    cv::Mat K(3, 3, CV_64F);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) K.at<double>(i, j) = camera.K(i, j);
    const auto& k = camera.distortion;
    const cv::Mat dist = (cv::Mat_<double>(1, 5) << k.k1, k.k2, k.p1, k.p2, k.k3);
    fs << "camera_width" << camera.width << "camera_height" << camera.height << "camera_matrix" << K
       << "camera_distortion" << dist;
}

RecordingReader::RecordingReader(const std::string& text, std::string source)
    : fs_(text.rfind("%YAML", 0) == 0 ? text : "%YAML:1.0\n" + text,
          cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML),
      source_(std::move(source)) {}

double RecordingReader::number(const char* key, double lo, double hi) const {
    const cv::FileNode n = fs_[key];
    if (n.empty()) throw CalibrationError(source_, key, "missing");
    if (!n.isReal() && !n.isInt()) throw CalibrationError(source_, key, "must be a number");
    const double v = static_cast<double>(n);
    if (!std::isfinite(v) || v < lo || v > hi) throw CalibrationError(source_, key, rangeText(lo, hi));
    return v;
}

int RecordingReader::integer(const char* key, int lo, int hi) const {
    const cv::FileNode n = fs_[key];
    if (n.empty()) throw CalibrationError(source_, key, "missing");
    if (!n.isInt()) throw CalibrationError(source_, key, "must be an integer");
    const int v = static_cast<int>(n);
    if (v < lo || v > hi) throw CalibrationError(source_, key, rangeText(lo, hi));
    return v;
}

}  // namespace keystone::vision
