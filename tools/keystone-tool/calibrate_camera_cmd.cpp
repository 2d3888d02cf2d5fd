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

#include "drivers/camera_keys.hpp"
#include "drivers/files.hpp"
#include "tools/keystone-tool/commands.hpp"
#include "vision/camera_calibration.hpp"

namespace keystone::tool {
namespace {

constexpr const char* kUsage =
    "usage: calibrate-camera IMAGE... --inner COLSxROWS --square METRES --out FILE.yml [--json]";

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
    drivers::mergeCameraKeys(existing, outPath, vision::CameraModel{});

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

    drivers::writeFileAtomic(outPath, drivers::mergeCameraKeys(existing, outPath, result.camera));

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
