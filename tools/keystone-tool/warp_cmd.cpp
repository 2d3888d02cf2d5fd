// keystone-tool warp: the renderer's warp, headless (CONVENTIONS.md,
// "Binaries").
//
//   warp --in IMG (--homography h0,...,h8 --size WxH | --map MAP.yml)
//        [--renderer gl|cpu] (--out OUT.png | --bench N [--json])
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

#include "gl/renderer.hpp"
#include "tools/keystone-tool/commands.hpp"

namespace keystone::tool {
namespace {

struct WarpArgs {
    std::string in, out, mapFile, renderer = "gl";
    std::optional<Eigen::Matrix3d> H_out_in;
    std::optional<cv::Size> size;
    int benchFrames = 0;
    bool json = false;
};

Eigen::Matrix3d parseHomography(const std::string& text) {
    Eigen::Matrix3d H;
    std::stringstream ss(text);
    std::string item;
    int n = 0;
    while (std::getline(ss, item, ',')) {
        if (n == 9) throw std::invalid_argument("--homography needs exactly 9 numbers, got more: " + text);
        char* end = nullptr;
        const double v = std::strtod(item.c_str(), &end);
        if (item.empty() || *end != '\0' || !std::isfinite(v))
            throw std::invalid_argument("--homography: '" + item + "' is not a finite number");
        H(n / 3, n % 3) = v;  // row-major
        ++n;
    }
    if (n != 9) throw std::invalid_argument("--homography needs exactly 9 numbers, got " + std::to_string(n));
    return H;
}

cv::Size parseSize(const std::string& text) {
    int w = 0, h = 0;
    char x = 0, extra = 0;
    if (std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || x != 'x' || w <= 0 || h <= 0)
        throw std::invalid_argument("--size must be WxH with positive integers, got '" + text + "'");
    return {w, h};
}

int parsePositive(const char* flag, const std::string& text) {
    char* end = nullptr;
    const long v = std::strtol(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0' || v <= 0 || v > 1000000)
        throw std::invalid_argument(std::string(flag) + " must be a positive integer, got '" + text + "'");
    return static_cast<int>(v);
}

WarpArgs parseArgs(int argc, char** argv) {
    WarpArgs a;
    for (int i = 1; i < argc; ++i) {
        const std::string flag = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) throw std::invalid_argument(flag + " needs a value");
            return argv[++i];
        };
        if (flag == "--in") a.in = value();
        else if (flag == "--out") a.out = value();
        else if (flag == "--homography") a.H_out_in = parseHomography(value());
        else if (flag == "--size") a.size = parseSize(value());
        else if (flag == "--map") a.mapFile = value();
        else if (flag == "--renderer") a.renderer = value();
        else if (flag == "--bench") a.benchFrames = parsePositive("--bench", value());
        else if (flag == "--json") a.json = true;
        else throw std::invalid_argument("unknown argument '" + flag + "'");
    }
    if (a.in.empty()) throw std::invalid_argument("--in IMG is required");
    if (a.H_out_in.has_value() == !a.mapFile.empty())
        throw std::invalid_argument("give exactly one of --homography (with --size) and --map");
    if (a.H_out_in && !a.size) throw std::invalid_argument("--homography needs --size WxH");
    if (!a.mapFile.empty() && a.size)
        throw std::invalid_argument("--size goes with --homography; a map has its own size");
    if (a.benchFrames == 0 && a.out.empty()) throw std::invalid_argument("--out OUT.png (or --bench N) is required");
    if (a.json && a.benchFrames == 0) throw std::invalid_argument("--json goes with --bench N");
    return a;
}

cv::Mat readMapKey(cv::FileStorage& fs, const std::string& file, const char* key) {
    cv::Mat m;
    const cv::FileNode node = fs[key];
    if (node.empty()) throw std::runtime_error(file + ": missing key " + key);
    node >> m;
    if (m.empty() || m.type() != CV_32FC1) throw std::runtime_error(file + ": " + key + " must be a CV_32F matrix");
    return m;
}

}  // namespace

int runWarp(int argc, char** argv) {
    const WarpArgs a = parseArgs(argc, argv);
    const gl::RendererKind kind = gl::parseRendererKind(a.renderer);

    const cv::Mat content = cv::imread(a.in, cv::IMREAD_COLOR);
    if (content.empty()) throw std::runtime_error("Failed to read image " + a.in);

    cv::Mat mapX, mapY;
    if (!a.mapFile.empty()) {
        cv::FileStorage fs;
        try {
            fs.open(a.mapFile, cv::FileStorage::READ);
        } catch (const cv::Exception& e) {
            throw std::runtime_error("Failed to parse map file " + a.mapFile + ": " + e.what());
        }
        if (!fs.isOpened()) throw std::runtime_error("Failed to open map file " + a.mapFile);
        mapX = readMapKey(fs, a.mapFile, "map_x");
        mapY = readMapKey(fs, a.mapFile, "map_y");
        if (mapX.size() != mapY.size()) throw std::runtime_error(a.mapFile + ": map_x and map_y differ in size");
    }

    std::unique_ptr<gl::Renderer> renderer;
    try {
        renderer = gl::makeRenderer(kind);
    } catch (const std::runtime_error& e) {
        throw std::runtime_error(std::string(e.what()) + " (--renderer cpu needs no GPU)");
    }
    renderer->setContent(content);
    if (a.H_out_in) renderer->setHomography(*a.H_out_in);
    else renderer->setMap(mapX, mapY);
    const cv::Size out = a.H_out_in ? *a.size : mapX.size();

    if (a.benchFrames > 0) {
        // One untimed frame first: shader compilation and allocation happen
        // on the first draw, not per frame.
        cv::Mat frame;
        renderer->draw(out);
        renderer->readback(frame);
        const auto t0 = std::chrono::steady_clock::now();
        for (int i = 0; i < a.benchFrames; ++i) {
            renderer->draw(out);
            renderer->readback(frame);
        }
        const double ms =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / a.benchFrames;
        if (a.json) std::printf("{\"ms_per_frame\": %.4f}\n", ms);
        else std::printf("%s renderer, %dx%d: %.3f ms per frame (%d frames, with readback)\n",
                         std::string(renderer->name()).c_str(), out.width, out.height, ms, a.benchFrames);
        return 0;
    }

    const cv::Mat result = renderer->render(out);
    bool written = false;
    try {
        written = cv::imwrite(a.out, result);
    } catch (const cv::Exception& e) {
        throw std::runtime_error("Failed to write " + a.out + ": " + e.what());
    }
    if (!written) throw std::runtime_error("Failed to write " + a.out);
    return 0;
}

}  // namespace keystone::tool
