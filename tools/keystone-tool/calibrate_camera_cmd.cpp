// keystone-tool calibrate-camera: camera intrinsics from photographs of a
// printed checkerboard (CONVENTIONS.md, "Binaries").
//
//   calibrate-camera IMAGE... --inner COLSxROWS --square METRES --out FILE.yml [--json]
//
// Writes camera_width, camera_height, camera_matrix and camera_distortion to
// FILE.yml atomically, keeping every other key of an existing FILE.yml. With
// --json prints {"rms_px", "camera_matrix", "camera_distortion",
// "images_used", "images_rejected"}; without it a short report with each
// image's reprojection error. Images without the board and images that do
// not fit the others are named on stderr and listed in images_rejected.
// Exit status 1, FILE.yml untouched, on a bad argument, an unreadable image,
// an unreadable FILE.yml or fewer than 3 usable images.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivers/files.hpp"
#include "tools/keystone-tool/commands.hpp"
#include "vision/camera_calibration.hpp"

namespace keystone::tool {
namespace {

constexpr const char* kUsage =
    "usage: calibrate-camera IMAGE... --inner COLSxROWS --square METRES --out FILE.yml [--json]";
const char* const kCameraKeys[] = {"camera_width", "camera_height", "camera_matrix", "camera_distortion"};

cv::Size parseInner(const std::string& text) {
    int w = 0, h = 0;
    char x = 0, extra = 0;
    if (std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || x != 'x' || w < 2 || h < 2 || w > 1000 ||
        h > 1000)
        throw std::invalid_argument("--inner must be COLSxROWS, integers from 2 to 1000, got '" + text + "'");
    return {w, h};
}

double parseSquare(const std::string& text) {
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || !std::isfinite(v) || v <= 0 || v > 10)
        throw std::invalid_argument("--square must be the side of one square in metres (0 < METRES <= 10), got '" +
                                    text + "'");
    return v;
}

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

// The new calibration file: the camera keys, then every other key of the
// existing file's text (empty when there is none) in its order.
std::string mergeCalibration(const std::string& existing, const std::string& path, const vision::CameraModel& camera) {
    cv::FileStorage out(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
    out << "camera_width" << camera.width << "camera_height" << camera.height;
    cv::Mat K(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) K.at<double>(r, c) = camera.K(r, c);
    const auto& d = camera.distortion;
    out << "camera_matrix" << K << "camera_distortion" << cv::Mat(cv::Matx<double, 1, 5>(d.k1, d.k2, d.p1, d.p2, d.k3));
    const auto first = existing.find_first_not_of(" \t\r\n");
    if (first != std::string::npos) {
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
            if (!isCameraKey(node.name())) copyNode(out, node.name(), node);
        }
    }
    return out.releaseAndGetString();
}

void appendNumbers(std::string& out, const double* v, int n) {
    char buf[40];
    out += '[';
    for (int i = 0; i < n; ++i) {
        std::snprintf(buf, sizeof buf, "%s%.10g", i ? ", " : "", v[i]);
        out += buf;
    }
    out += ']';
}

std::string jsonString(const std::string& s) {
    std::string out = "\"";
    for (const char c : s) {
        if (c == '"' || c == '\\') out += '\\';
        if (static_cast<unsigned char>(c) < 0x20) continue;
        out += c;
    }
    return out + "\"";
}

}  // namespace

int runCalibrateCamera(int argc, char** argv) {
    std::vector<std::string> images;
    std::optional<cv::Size> inner;
    std::optional<double> square;
    std::string outPath;
    bool json = false;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        const auto value = [&]() -> std::string {
            if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
            return argv[++i];
        };
        if (a == "--inner")
            inner = parseInner(value());
        else if (a == "--square")
            square = parseSquare(value());
        else if (a == "--out")
            outPath = value();
        else if (a == "--json")
            json = true;
        else if (!a.empty() && a[0] == '-')
            throw std::invalid_argument("unknown option '" + a + "'");
        else
            images.push_back(a);
    }
    if (images.empty()) throw std::invalid_argument(std::string("no IMAGE given; ") + kUsage);
    if (!inner) throw std::invalid_argument("--inner COLSxROWS is required");
    if (!square) throw std::invalid_argument("--square METRES is required");
    if (outPath.empty()) throw std::invalid_argument("--out FILE.yml is required");

    // The existing file is read first, so that a bad one stops the run before
    // the work and is never overwritten.
    std::string existing;
    if (std::filesystem::exists(outPath)) existing = drivers::readFile(outPath);
    mergeCalibration(existing, outPath, vision::CameraModel{});

    std::vector<vision::CalibrationView> views;
    std::vector<std::string> rejected;
    cv::Size imageSize;
    for (const auto& path : images) {
        const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
        if (image.empty()) throw std::runtime_error("cannot read image '" + path + "'");
        if (imageSize.empty())
            imageSize = image.size();
        else if (image.size() != imageSize)
            throw std::runtime_error("image '" + path + "' is " + std::to_string(image.cols) + "x" +
                                     std::to_string(image.rows) + ", the first one " + std::to_string(imageSize.width) +
                                     "x" + std::to_string(imageSize.height) + "; all must come from one camera mode");
        const auto corners = vision::findBoardCorners(image, *inner);
        if (!corners) {
            std::fprintf(stderr, "calibrate-camera: %s: no %dx%d board found, skipped\n", path.c_str(), inner->width,
                         inner->height);
            rejected.push_back(path);
            continue;
        }
        views.push_back({path, corners->corners});
    }

    const auto result = vision::calibrateCameraFromViews(views, imageSize, *inner, *square);
    for (const auto& m : result.messages) std::fprintf(stderr, "calibrate-camera: %s\n", m.c_str());
    rejected.insert(rejected.end(), result.rejected.begin(), result.rejected.end());
    const int used = static_cast<int>(views.size() - result.rejected.size());

    drivers::writeFileAtomic(outPath, mergeCalibration(existing, outPath, result.camera));

    const auto& K = result.camera.K;
    const double k[9] = {K(0, 0), K(0, 1), K(0, 2), K(1, 0), K(1, 1), K(1, 2), K(2, 0), K(2, 1), K(2, 2)};
    const auto& dd = result.camera.distortion;
    const double d[5] = {dd.k1, dd.k2, dd.p1, dd.p2, dd.k3};
    if (json) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "{\"rms_px\": %.6f, \"camera_matrix\": ", result.rmsPx);
        std::string out = buf;
        appendNumbers(out, k, 9);
        out += ", \"camera_distortion\": ";
        appendNumbers(out, d, 5);
        out += ", \"images_used\": " + std::to_string(used) + ", \"images_rejected\": [";
        for (size_t i = 0; i < rejected.size(); ++i) out += (i ? ", " : "") + jsonString(rejected[i]);
        std::printf("%s]}\n", out.c_str());
    } else {
        std::printf("calibrated from %d of %zu images: RMS %.4f px\n", used, images.size(), result.rmsPx);
        std::printf("  fx %.3f  fy %.3f  cx %.3f  cy %.3f\n", k[0], k[4], k[2], k[5]);
        std::printf("  k1 %.6f  k2 %.6f  p1 %.6f  p2 %.6f  k3 %.6f\n", d[0], d[1], d[2], d[3], d[4]);
        for (const auto& v : result.views)
            std::printf("  %-8s %.4f px  %s\n", v.used ? "used" : "dropped", v.rmsPx, v.name.c_str());
        std::printf("wrote the camera keys of %s\n", outPath.c_str());
    }
    return 0;
}

}  // namespace keystone::tool
