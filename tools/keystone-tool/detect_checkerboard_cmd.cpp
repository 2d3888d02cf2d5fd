// keystone-tool detect-checkerboard: the projected checkerboard's corners in
// one image (CONVENTIONS.md, "Binaries").
//
//   detect-checkerboard IMAGE --inner COLSxROWS [--json] [--draw OUT.png]
//
// Prints {"found": bool, "corners": [[x, y], ...], "ms": number} with
// --json (plus "reason" when not found), a short text otherwise; corners
// row-major from the top-left inner corner as the camera sees it, camera
// pixels; ms is the detection time without decoding. Exit status 0 whether
// or not the board is found; 1 on a bad argument or an unreadable image.
#include <chrono>
#include <cstdio>
#include <cstring>
#include <optional>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "tools/keystone-tool/commands.hpp"
#include "vision/surface/checkerboard.hpp"

namespace keystone::tool {
namespace {

cv::Size parseInner(const std::string& text) {
    int w = 0, h = 0;
    char x = 0, extra = 0;
    if (std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || x != 'x' || w < 2 || h < 2 || w > 1000 ||
        h > 1000)
        throw std::invalid_argument("--inner must be COLSxROWS, integers from 2 to 1000, got '" + text + "'");
    return {w, h};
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

void draw(const cv::Mat& image, const vision::surface::CheckerboardDetection& d, cv::Size inner, const std::string& path) {
    cv::Mat out;
    if (image.channels() == 1)
        cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
    else
        out = image.clone();
    for (const auto& [a, b] : d.edges)
        cv::line(out, d.candidates[static_cast<size_t>(a)], d.candidates[static_cast<size_t>(b)], {0, 160, 0}, 1, cv::LINE_AA);
    for (const auto& c : d.candidates) cv::circle(out, c, 2, {0, 0, 255}, 1, cv::LINE_AA);
    if (d.found) {
        for (int r = 0; r < inner.height; ++r)
            for (int c = 0; c < inner.width; ++c) {
                const cv::Point2d p = d.corners[static_cast<size_t>(r * inner.width + c)];
                const cv::Scalar colour(255 * (r % 3 == 0), 255 * (r % 3 == 1), 255 * (r % 3 == 2));
                if (c > 0) cv::line(out, d.corners[static_cast<size_t>(r * inner.width + c - 1)], p, colour, 2, cv::LINE_AA);
                cv::circle(out, p, 4, colour, 1, cv::LINE_AA);
                if (c == 0 || r == 0)
                    cv::putText(out, c == 0 ? std::to_string(r) : std::to_string(c), p + cv::Point2d(4, -4),
                                cv::FONT_HERSHEY_SIMPLEX, 0.35, {0, 255, 255}, 1, cv::LINE_AA);
            }
    }
    if (!cv::imwrite(path, out)) throw std::runtime_error("cannot write --draw image '" + path + "'");
}

}  // namespace

int runDetectCheckerboard(int argc, char** argv) {
    std::string imagePath, drawPath;
    std::optional<cv::Size> inner;
    bool json = false;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        const auto value = [&]() -> std::string {
            if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
            return argv[++i];
        };
        if (a == "--inner")
            inner = parseInner(value());
        else if (a == "--json")
            json = true;
        else if (a == "--draw")
            drawPath = value();
        else if (!a.empty() && a[0] == '-')
            throw std::invalid_argument("unknown option '" + a + "'");
        else if (imagePath.empty())
            imagePath = a;
        else
            throw std::invalid_argument("one IMAGE only, got '" + imagePath + "' and '" + a + "'");
    }
    if (imagePath.empty()) throw std::invalid_argument("usage: detect-checkerboard IMAGE --inner COLSxROWS [--json] [--draw OUT.png]");
    if (!inner) throw std::invalid_argument("--inner COLSxROWS is required");
    const cv::Mat image = cv::imread(imagePath, cv::IMREAD_COLOR);
    if (image.empty()) throw std::runtime_error("cannot read image '" + imagePath + "'");

    const auto start = std::chrono::steady_clock::now();
    const auto d = vision::surface::detectCheckerboard(image, *inner);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();

    if (json) {
        std::string out = std::string("{\"found\": ") + (d.found ? "true" : "false") + ", \"corners\": [";
        char buf[64];
        for (size_t k = 0; k < d.corners.size(); ++k) {
            std::snprintf(buf, sizeof buf, "%s[%.4f, %.4f]", k ? ", " : "", d.corners[k].x, d.corners[k].y);
            out += buf;
        }
        std::snprintf(buf, sizeof buf, "], \"ms\": %.3f", ms);
        out += buf;
        if (!d.found) out += ", \"reason\": " + jsonString(d.reason);
        std::printf("%s}\n", out.c_str());
    } else if (d.found) {
        std::printf("found %dx%d corners in %.2f ms\n", inner->width, inner->height, ms);
    } else {
        std::printf("not found (%s) in %.2f ms\n", d.reason.c_str(), ms);
    }
    if (!drawPath.empty()) draw(image, d, *inner, drawPath);
    return 0;
}

}  // namespace keystone::tool
