#include "vision/calibration_update.hpp"

#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>
#include <sstream>
#include <vector>

#include "vision/calibration.hpp"

namespace keystone::vision {

namespace {

// A top-level key of FileStorage YAML starts in the first column; what
// follows, indented, is its value. Directives (%YAML), document markers
// (---, ...) and comments belong to no key.
std::string topLevelKey(const std::string& line) {
    if (line.empty() || line[0] == ' ' || line[0] == '\t' || line[0] == '#' || line[0] == '%' || line[0] == '-' ||
        line[0] == '.')
        return {};
    const auto colon = line.find(':');
    if (colon == std::string::npos) return {};
    std::string key = line.substr(0, colon);
    while (!key.empty() && key.back() == ' ') key.pop_back();
    if (key.size() >= 2 && (key.front() == '"' || key.front() == '\'') && key.back() == key.front())
        key = key.substr(1, key.size() - 2);
    return key;
}

// "R: !!opencv-matrix ..." as FileStorage writes it, without its header.
std::string entry(const std::string& key, const cv::Mat& value) {
    cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    fs << key << value;
    std::istringstream in(fs.releaseAndGetString());
    std::string out, line;
    while (std::getline(in, line)) {
        if (line.rfind("%YAML", 0) == 0 || line == "---" || line == "...") continue;
        out += line + "\n";
    }
    return out;
}

}  // namespace

std::string replaceExtrinsics(const std::string& existing, const std::string& source, const Eigen::Matrix3d& R,
                              const Eigen::Vector3d& t) {
    // The file must be a calibration to begin with: its own error otherwise.
    const ProCamPair old = parseCalibration(existing, source);
    cv::Mat Rm, tm;
    cv::eigen2cv(R, Rm);
    cv::eigen2cv(t, tm);
    std::istringstream in(existing);
    std::string out, line, current;
    bool wroteR = false, wroteT = false;
    while (std::getline(in, line)) {
        const std::string key = topLevelKey(line);
        if (!key.empty() || line.rfind("...", 0) == 0) current = key;
        if (current == "R" || current == "t") {
            bool& wrote = current == "R" ? wroteR : wroteT;
            if (!wrote) out += entry(current, current == "R" ? Rm : tm);
            wrote = true;
            continue;
        }
        out += line + "\n";
    }
    if (!wroteR) out += entry("R", Rm);
    if (!wroteT) out += entry("t", tm);
    // What a reader will see: the new extrinsics, the rest as it was.
    ProCamPair back;
    try {
        back = parseCalibration(out, source);
    } catch (const CalibrationError& e) {
        throw CalibrationError(source, e.key(), std::string("R and t could not be replaced (") + e.what() +
                                                    "); left unchanged");
    }
    if (!((back.R - R).norm() < 1e-12 && (back.t - t).norm() < 1e-12 && (back.camera.K - old.camera.K).norm() == 0 &&
          (back.projector.K - old.projector.K).norm() == 0))
        throw CalibrationError(source, "R", "R and t could not be replaced as written; left unchanged");
    return out;
}

}  // namespace keystone::vision
