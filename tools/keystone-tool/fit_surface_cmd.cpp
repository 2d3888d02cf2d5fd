// keystone-tool fit-surface: the non-planar calibration from one photograph
// of the projected checkerboard (CONVENTIONS.md, "Binaries").
//
//   fit-surface --capture IMG --inner COLSxROWS --proj-corners FILE.json
//               --projector WxH --content WxH --out MAP.yml [--draw OUT.png]
//               [--extend]
//
// Prints one JSON object: the fit's RMS in camera and projector pixels, the
// patches per side, target_rect and the time from image in hand to map
// ready (detection included, decoding and writing excluded). Without
// --extend the map and target_rect keep inside the corner grid, as the
// conventions describe; with it they reach beyond the grid as far as the
// fit is shown to extrapolate (vision/surface/extension.hpp), and the
// object says how far (extended_px, ring_rms_camera_px, ring_max_camera_px)
// or why not (not_extended).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string>

#include "drivers/files.hpp"
#include "tools/keystone-tool/commands.hpp"
#include "vision/surface/checkerboard.hpp"
#include "vision/surface/surface_fit.hpp"

namespace keystone::tool {
namespace {

cv::Size parseDims(const std::string& flag, const std::string& text, char sep) {
    int w = 0, h = 0;
    char x = 0, extra = 0;
    if (std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || x != sep || w <= 0 || h <= 0)
        throw std::invalid_argument(flag + " must be " + (sep == 'x' ? "AxB" : "A,B") + " with positive integers, got '" +
                                    text + "'");
    return {w, h};
}

std::vector<cv::Point2d> readCorners(const std::string& path) {
    nlohmann::json j;
    try {
        j = nlohmann::json::parse(drivers::readFile(path));
    } catch (const nlohmann::json::exception& e) {
        throw std::runtime_error(path + ": not JSON: " + e.what());
    }
    // Either a bare list or {"corners": [...]}.
    if (j.is_object() && j.contains("corners")) j = j["corners"];
    if (!j.is_array()) throw std::runtime_error(path + ": expected a list of [x, y] corners");
    std::vector<cv::Point2d> out;
    for (size_t i = 0; i < j.size(); ++i) {
        const auto& p = j[i];
        if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
            throw std::runtime_error(path + ": corner " + std::to_string(i) + " is not [x, y]");
        out.emplace_back(p[0].get<double>(), p[1].get<double>());
    }
    return out;
}

}  // namespace

int runFitSurface(int argc, char** argv) {
    std::string capture, cornersFile, out, draw;
    bool extend = false;
    cv::Size inner, projector, content;
    for (int i = 1; i < argc; ++i) {
        const std::string flag = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) throw std::invalid_argument(flag + " needs a value");
            return argv[++i];
        };
        if (flag == "--capture") capture = value();
        else if (flag == "--inner") inner = parseDims(flag, value(), 'x');
        else if (flag == "--proj-corners") cornersFile = value();
        else if (flag == "--projector") projector = parseDims(flag, value(), 'x');
        else if (flag == "--content") content = parseDims(flag, value(), 'x');
        else if (flag == "--out") out = value();
        else if (flag == "--draw") draw = value();
        else if (flag == "--extend") extend = true;
        else throw std::invalid_argument("unknown option " + flag);
    }
    if (capture.empty() || cornersFile.empty() || out.empty() || inner.empty() || projector.empty() || content.empty())
        throw std::invalid_argument("needs --capture, --inner, --proj-corners, --projector, --content and --out");

    const cv::Mat image = cv::imread(capture, cv::IMREAD_COLOR);
    if (image.empty()) throw std::runtime_error("Failed to read " + capture + ": not an image");
    vision::surface::ProjectorCorners corners;
    corners.projector = projector;
    corners.projected = readCorners(cornersFile);
    if (corners.projected.size() != static_cast<size_t>(inner.area()))
        throw std::runtime_error(cornersFile + ": " + std::to_string(corners.projected.size()) + " corners, --inner " +
                                 std::to_string(inner.width) + "x" + std::to_string(inner.height) + " needs " +
                                 std::to_string(inner.area()));

    const auto t0 = std::chrono::steady_clock::now();
    const vision::surface::CheckerboardDetection detection = vision::surface::detectCheckerboard(image, inner);
    if (!detection.found) throw std::runtime_error(capture + ": checkerboard not found: " + detection.reason);
    corners.seen = detection.corners;
    vision::surface::SurfaceFitOptions options;
    options.extendBeyondGrid = extend;
    const vision::surface::SurfaceFit fit = vision::surface::fitSurface({corners}, inner, content, image.size(), options);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!fit.ok) throw std::runtime_error(capture + ": " + fit.reason);

    const auto& m = fit.mappings[0];
    drivers::writeFileAtomic(out, vision::surface::serializeWarpMap(fit.maps[0], m.rmsCameraPx, m.rmsProjectorPx));
    if (!draw.empty() && !cv::imwrite(draw, vision::surface::drawSurfaceFit(image, fit)))
        throw std::runtime_error("Failed to write " + draw);

    const cv::Rect2d& r = fit.targetRect;
    nlohmann::json j = {{"rms_camera_px", m.rmsCameraPx},     {"max_camera_px", m.maxCameraPx},
                        {"rms_projector_px", m.rmsProjectorPx}, {"patches", m.cellsCamFromProj},
                        {"target_rect", {r.x, r.y, r.width, r.height}}, {"ms", ms}};
    if (!fit.extensions.empty()) {
        const vision::surface::GridExtension& e = fit.extensions.front();
        j["extended_px"] = e.px;
        j["ring_rms_camera_px"] = e.ringRmsPx;
        j["ring_max_camera_px"] = e.ringMaxPx;
        if (!e.reason.empty()) j["not_extended"] = e.reason;
    }
    std::printf("%s\n", j.dump().c_str());
    return 0;
}

}  // namespace keystone::tool
