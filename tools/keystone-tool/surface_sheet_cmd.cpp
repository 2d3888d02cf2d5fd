// keystone-tool surface-sheet: the contact sheet of the surface demo (make
// demo-surface). Takes the daemon's own output images (snapshots through
// its socket: before calibration, after it, and the two outputs of a
// two-projector daemon) and shows what the simulated viewer camera sees of
// each on the rig's curved screens (sim::viewerRigScene), side by side: the
// uncorrected picture, the corrected one, and two projectors corrected and
// blended. Prints the luminance step across the blended picture's columns.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivers/files.hpp"
#include "sim/checkerboard_cases.hpp"
#include "tools/keystone-tool/commands.hpp"
#include "vision/surface/warp_map.hpp"

namespace keystone::tool {

namespace {

cv::Mat readImage(const std::string& path) {
    cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
    if (m.empty()) throw std::runtime_error(path + ": not an image OpenCV can read");
    return m;
}

void label(cv::Mat& img, const std::string& text) {
    cv::putText(img, text, {8, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
    cv::putText(img, text, {8, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
}

// Worst deviation of the linear light's column profile (median over the
// rows) from its median, inside `rect` shrunk by 3% (5% vertically).
double columnStep(const cv::Mat& seen, const cv::Rect2d& rect, double gamma) {
    cv::Mat grey, light;
    cv::cvtColor(seen, grey, cv::COLOR_BGR2GRAY);
    grey.convertTo(light, CV_32F, 1.0 / 255);
    cv::pow(light, gamma, light);
    const int x0 = std::max(0, static_cast<int>(std::ceil(rect.x + 0.03 * rect.width)));
    const int x1 = std::min(light.cols - 1, static_cast<int>(rect.br().x - 0.03 * rect.width));
    const int y0 = std::max(0, static_cast<int>(std::ceil(rect.y + 0.05 * rect.height)));
    const int y1 = std::min(light.rows - 1, static_cast<int>(rect.br().y - 0.05 * rect.height));
    if (x1 <= x0 || y1 <= y0) return 0;
    std::vector<double> columns;
    for (int x = x0; x <= x1; ++x) {
        std::vector<float> v;
        for (int y = y0; y <= y1; ++y) v.push_back(light.at<float>(y, x));
        std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
        columns.push_back(v[v.size() / 2]);
    }
    std::vector<double> sorted = columns;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
    const double median = sorted[sorted.size() / 2];
    double worst = 0;
    for (double c : columns) worst = std::max(worst, std::abs(c / median - 1));
    return worst;
}

}  // namespace

int runSurfaceSheet(int argc, char** argv) {
    std::string before, after, pair0, pair1, pairMap, out = "demo-out";
    for (int i = 1; i < argc; ++i) {
        const auto value = [&](const char* flag) -> std::string {
            if (i + 1 >= argc) throw std::runtime_error(std::string(flag) + " needs a value");
            return argv[++i];
        };
        if (!std::strcmp(argv[i], "--before")) before = value("--before");
        else if (!std::strcmp(argv[i], "--after")) after = value("--after");
        else if (!std::strcmp(argv[i], "--pair")) {
            const std::string v = value("--pair");
            const size_t comma = v.find(',');
            if (comma == std::string::npos) throw std::runtime_error("--pair needs OUTPUT0.png,OUTPUT1.png");
            pair0 = v.substr(0, comma);
            pair1 = v.substr(comma + 1);
        } else if (!std::strcmp(argv[i], "--pair-map")) pairMap = value("--pair-map");
        else if (!std::strcmp(argv[i], "--out")) out = value("--out");
        else throw std::runtime_error(std::string("unknown option ") + argv[i]);
    }
    if (before.empty() || after.empty() || pair0.empty())
        throw std::runtime_error("usage: surface-sheet --before OUT.png --after OUT.png --pair OUT0.png,OUT1.png "
                                 "[--pair-map MAP.yml] [--out DIR]");
    const cv::Mat b = readImage(before), a = readImage(after), p0 = readImage(pair0), p1 = readImage(pair1);
    if (b.size() != a.size() || p0.size() != p1.size())
        throw std::runtime_error("the before and after images, and the pair's two, must each be of one size");

    const sim::CheckerboardCapture single(sim::viewerRigScene(a.size(), 1));
    const sim::CheckerboardCapture two(sim::viewerRigScene(p0.size(), 2));
    cv::Mat seenBefore = single.render({b}, 1), seenAfter = single.render({a}, 2);
    cv::Mat seenPair = two.render({p0, p1}, 3);
    std::string stepText;
    if (!pairMap.empty()) {
        const vision::surface::WarpMap w = vision::surface::parseWarpMap(drivers::readFile(pairMap), pairMap);
        const double step = columnStep(seenPair, w.targetRect, two.scene().gamma);
        char text[96];
        std::snprintf(text, sizeof text, "%.1f%%", 100 * step);
        stepText = text;
        std::printf("two projectors: luminance of the columns across the picture within %s of their median "
                    "(hot spot, vignetting and fall-off included)\n", text);
        cv::rectangle(seenPair, cv::Rect(w.targetRect), cv::Scalar(0, 0, 255), 1, cv::LINE_AA);
    }
    label(seenBefore, "viewer's view, not corrected");
    label(seenAfter, "corrected (calibrate surface)");
    label(seenPair, "two projectors, blended" + (stepText.empty() ? std::string() : " (columns within " + stepText + ")"));
    cv::Mat sheet;
    cv::hconcat(std::vector<cv::Mat>{seenBefore, seenAfter, seenPair}, sheet);
    std::filesystem::create_directories(out);
    const std::string path = out + "/surface-sheet.png";
    std::vector<uchar> png;
    if (!cv::imencode(".png", sheet, png)) throw std::runtime_error("Failed to encode " + path);
    drivers::writeFileAtomic(path, std::string(png.begin(), png.end()));
    std::printf("wrote %s\n", path.c_str());
    return 0;
}

}  // namespace keystone::tool
