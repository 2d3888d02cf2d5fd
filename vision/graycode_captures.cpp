#include "vision/graycode_captures.hpp"

#include <cmath>
#include <opencv2/core.hpp>

#include "vision/calibration.hpp"
#include "vision/recording_reader.hpp"

namespace keystone::vision {

std::string serializeGrayCodeRecording(const GrayCodeRecording& r) {
    cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    fs << "method" << "graycode";
    writeRecordedCamera(fs, r.camera);
    fs << "board_cols" << r.board.inner.width << "board_rows" << r.board.inner.height << "board_square"
       << r.board.squareMetres;
    fs << "projector_width" << r.code.width << "projector_height" << r.code.height << "code_period_px"
       << r.code.periodPx << "code_phase_steps" << r.code.phaseSteps << "code_gamma" << r.code.gamma;
    fs << "poses" << r.poses;
    return fs.releaseAndGetString();
}

std::string recordedMethod(const std::string& text, const std::string& source) {
    const RecordingReader keys(text, source);
    const cv::FileNode n = keys.node("method");
    if (n.empty()) return "crosses";
    if (!n.isString()) throw CalibrationError(source, "method", "must be a string");
    const std::string m = static_cast<std::string>(n);
    if (m != "graycode" && m != "crosses")
        throw CalibrationError(source, "method", "'" + m + "' is not graycode or crosses");
    return m;
}

GrayCodeRecording parseGrayCodeRecording(const std::string& text, const std::string& source) {
    GrayCodeRecording r;
    r.camera = parseCameraCalibration(text, source);
    const RecordingReader keys(text, source);
    const auto number = [&](const char* key, double lo, double hi) { return keys.number(key, lo, hi); };
    const auto integer = [&](const char* key, int lo, int hi) { return keys.integer(key, lo, hi); };
    if (recordedMethod(text, source) != "graycode") throw CalibrationError(source, "method", "not a Gray code session");
    r.board.inner = {integer("board_cols", 2, 64), integer("board_rows", 2, 64)};
    r.board.squareMetres = number("board_square", 0.002, 1);
    r.code.width = integer("projector_width", 16, 16384);
    r.code.height = integer("projector_height", 16, 16384);
    r.code.periodPx = integer("code_period_px", 4, 1024);
    if (r.code.periodPx % 2 != 0) throw CalibrationError(source, "code_period_px", "must be even");
    r.code.phaseSteps = integer("code_phase_steps", 3, 64);
    r.code.gamma = number("code_gamma", 0.2, 5);
    r.poses = integer("poses", 0, 1000);
    return r;
}

}  // namespace keystone::vision
