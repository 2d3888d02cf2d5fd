#include "vision/calibration.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

namespace keystone::vision {

CalibrationError::CalibrationError(std::string file, std::string key, const std::string& reason)
    : std::runtime_error(key.empty() ? file + ": " + reason : file + ": " + key + ": " + reason),
      file_(std::move(file)),
      key_(std::move(key)) {}

namespace {

// OpenCV's parse errors carry "<buffer start>(<line>): <what>" in
// Exception::func and only the parser's name in err; make one short line.
std::string describe(const cv::Exception& e, int lineOffset) {
    const auto close = e.func.rfind("): ");
    const auto open = close == std::string::npos ? std::string::npos : e.func.rfind('(', close);
    if (open != std::string::npos) {
        const std::string line = e.func.substr(open + 1, close - open - 1);
        const std::string what = e.func.substr(close + 3);
        if (!line.empty() && line.find_first_not_of("0123456789") == std::string::npos)
            return "line " + std::to_string(std::max(1, std::stoi(line) - lineOffset)) + ": " + what;
    }
    return e.err;
}

class Reader {
public:
    Reader(const cv::FileStorage& fs, const std::string& source) : fs_(fs), source_(source) {}

    [[noreturn]] void fail(const std::string& key, const std::string& reason) const {
        throw CalibrationError(source_, key, reason);
    }

    cv::FileNode node(const std::string& key) const {
        const cv::FileNode n = fs_[key];
        if (n.empty() || n.isNone()) fail(key, "missing");
        return n;
    }

    // An image size: 1 to 16384 pixels (no camera or projector is larger;
    // a larger number would make the daemon allocate gigabytes).
    int imageSize(const std::string& key) const {
        constexpr int kMax = 16384;
        const cv::FileNode n = node(key);
        if (!n.isInt()) fail(key, "expected an integer");
        const int v = static_cast<int>(n);
        if (v <= 0) fail(key, "must be positive, got " + std::to_string(v));
        if (v > kMax) fail(key, "must be at most " + std::to_string(kMax) + ", got " + std::to_string(v));
        return v;
    }

    // A matrix of `rows` x `cols` (or its transpose when `vector` is set:
    // 1x5 and 5x1 are the same coefficients), finite, as doubles.
    cv::Mat matrix(const std::string& key, int rows, int cols, bool vector = false) const {
        const cv::FileNode n = node(key);
        if (!n.isMap()) fail(key, "expected an opencv-matrix");
        cv::Mat m;
        try {
            n >> m;
        } catch (const cv::Exception& e) {
            fail(key, "not a readable matrix (" + describe(e, 0) + ")");
        }
        if (m.empty()) fail(key, "not a readable matrix");
        if (m.channels() != 1) fail(key, "expected a single-channel matrix");
        if (vector && m.rows == cols && m.cols == rows) m = m.t();
        if (m.rows != rows || m.cols != cols)
            fail(key, "expected " + std::to_string(rows) + "x" + std::to_string(cols) + ", got " +
                          std::to_string(m.rows) + "x" + std::to_string(m.cols));
        cv::Mat d;
        m.convertTo(d, CV_64F);
        for (int r = 0; r < d.rows; ++r)
            for (int c = 0; c < d.cols; ++c)
                if (!std::isfinite(d.at<double>(r, c))) fail(key, "non-finite value");
        return d;
    }

    Eigen::Matrix3d intrinsics(const std::string& key) const {
        Eigen::Matrix3d K;
        cv::cv2eigen(matrix(key, 3, 3), K);
        if (!(K(0, 0) > 0) || !(K(1, 1) > 0)) fail(key, "focal lengths must be positive");
        if (K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0 || K(2, 2) != 1)
            fail(key, "not an intrinsics matrix (expected upper triangular with last row 0 0 1)");
        return K;
    }

private:
    const cv::FileStorage& fs_;
    const std::string& source_;
};

}  // namespace

namespace {

// The text opened as FileStorage YAML, or a CalibrationError.
cv::FileStorage openYaml(const std::string& text, const std::string& source) {
    // FileStorage reads from memory with MEMORY. It picks the format from the
    // text's first bytes, not from the flags, and recognises YAML only by its
    // "%YAML" directive, which hand-written or script-written files often
    // lack: supply it so that the text is always read as YAML. Malformed text
    // is reported by throwing cv::Exception or by not opening.
    const auto first = text.find_first_not_of(" \t\r\n");
    if (first == std::string::npos) throw CalibrationError(source, "", "empty file");
    const bool directive = text.compare(first, 5, "%YAML") == 0;
    const std::string yaml = directive ? text : "%YAML:1.0\n" + text;
    cv::FileStorage fs;
    try {
        if (!fs.open(yaml, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML))
            throw CalibrationError(source, "", "not a FileStorage YAML file");
    } catch (const cv::Exception& e) {
        throw CalibrationError(source, "", "not a FileStorage YAML file (" + describe(e, directive ? 0 : 1) + ")");
    }
    if (!fs.root().isMap()) throw CalibrationError(source, "", "not a FileStorage YAML file (no top-level map)");
    return fs;
}

CameraModel readCamera(const Reader& in) {
    CameraModel camera;
    camera.width = in.imageSize("camera_width");
    camera.height = in.imageSize("camera_height");
    camera.K = in.intrinsics("camera_matrix");
    const cv::Mat dist = in.matrix("camera_distortion", 1, 5, true);
    camera.distortion = {dist.at<double>(0), dist.at<double>(1), dist.at<double>(2), dist.at<double>(3),
                         dist.at<double>(4)};
    return camera;
}

}  // namespace

CameraModel parseCameraCalibration(const std::string& text, const std::string& source, bool* projectorKeys) {
    const cv::FileStorage fs = openYaml(text, source);
    if (projectorKeys) {
        *projectorKeys = false;
        for (const char* key : {"projector_width", "projector_height", "projector_matrix", "R", "t"})
            *projectorKeys = *projectorKeys || !fs[key].empty();
    }
    return readCamera(Reader(fs, source));
}

ProCamPair parseCalibration(const std::string& text, const std::string& source) {
    const cv::FileStorage fs = openYaml(text, source);
    const Reader in(fs, source);
    ProCamPair pair;
    pair.camera = readCamera(in);
    pair.projector.width = in.imageSize("projector_width");
    pair.projector.height = in.imageSize("projector_height");
    pair.projector.K = in.intrinsics("projector_matrix");

    cv::cv2eigen(in.matrix("R", 3, 3), pair.R);
    const double orth = (pair.R.transpose() * pair.R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (orth > 1e-6) in.fail("R", "not a rotation (R^T R differs from I by " + std::to_string(orth) + ")");
    if (std::abs(pair.R.determinant() - 1) > 1e-6) in.fail("R", "not a rotation (det R is not +1)");

    cv::cv2eigen(in.matrix("t", 3, 1, true), pair.t);
    return pair;
}

std::string serializeCalibration(const ProCamPair& pair) {
    cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    cv::Mat K, Kp, R, t;
    cv::eigen2cv(pair.camera.K, K);
    cv::eigen2cv(pair.projector.K, Kp);
    cv::eigen2cv(pair.R, R);
    cv::eigen2cv(pair.t, t);
    const auto& k = pair.camera.distortion;
    const cv::Mat dist = (cv::Mat_<double>(1, 5) << k.k1, k.k2, k.p1, k.p2, k.k3);
    fs << "camera_width" << pair.camera.width;
    fs << "camera_height" << pair.camera.height;
    fs << "camera_matrix" << K;
    fs << "camera_distortion" << dist;
    fs << "projector_width" << pair.projector.width;
    fs << "projector_height" << pair.projector.height;
    fs << "projector_matrix" << Kp;
    fs << "R" << R;
    fs << "t" << t;
    return fs.releaseAndGetString();
}

}  // namespace keystone::vision
