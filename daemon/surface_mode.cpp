#include "daemon/surface_mode.hpp"

#include <chrono>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

#include "daemon/dir_files.hpp"
#include "drivers/files.hpp"
#include "sim/checkerboard_capture.hpp"
#include "vision/surface/surface_fit.hpp"
#include "vision/surface/warp_map.hpp"

namespace keystone::daemon {

namespace {

// The largest photograph a client may pass (a 24 MP JPEG is some 15 MiB).
constexpr size_t kMaxPhotoBytes = size_t{256} << 20;

double msSince(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

double fitFigure(const std::string& yaml, const char* key, const std::string& origin) {
    cv::FileStorage fs(yaml, cv::FileStorage::READ | cv::FileStorage::MEMORY);
    const cv::FileNode n = fs[key];
    if (n.empty()) return 0;  // a map written by another tool may not say
    if (!n.isReal() && !n.isInt()) throw std::runtime_error(origin + ": " + key + ": must be a number");
    const double v = static_cast<double>(n);
    if (!std::isfinite(v) || v < 0) throw std::runtime_error(origin + ": " + key + ": must be finite and >= 0");
    return v;
}

}  // namespace

SurfaceMap parseSurfaceMap(const std::string& yaml, const std::string& origin) {
    vision::surface::WarpMap w = vision::surface::parseWarpMap(yaml, origin);
    SurfaceMap m;
    auto map = std::make_shared<ProjectorFrame::Map>();
    map->mapX = std::move(w.mapX);
    map->mapY = std::move(w.mapY);
    m.map = std::move(map);
    m.targetRect = w.targetRect;
    m.content = w.content;
    try {
        m.rmsCameraPx = fitFigure(yaml, "fit_rms_camera_px", origin);
        m.rmsProjectorPx = fitFigure(yaml, "fit_rms_projector_px", origin);
    } catch (const cv::Exception& e) {
        throw std::runtime_error(origin + ": " + e.what());
    }
    m.path = origin;
    return m;
}

nlohmann::json surfaceMapJson(const SurfaceMap& m) {
    const cv::Rect2d& r = m.targetRect;
    return {{"map", m.path},
            {"size", {m.map->mapX.cols, m.map->mapX.rows}},
            {"content", {m.content.width, m.content.height}},
            {"target_rect", {r.x, r.y, r.width, r.height}},
            {"rms_camera_px", m.rmsCameraPx},
            {"rms_projector_px", m.rmsProjectorPx}};
}

cv::Mat renderSimulatedViewerCapture(const cv::Mat& projectorImage, uint64_t seed) {
    sim::CaptureScene scene = sim::defaultCaptureScene(sim::makeCylinderSurface(1.2), {640, 480});
    scene.projectors.front() = sim::aimedProjector(scene, projectorImage.size(), Eigen::Vector3d(0.02, -0.12, 0.05),
                                                   Eigen::Vector3d::Zero());
    const sim::CheckerboardCapture capture(std::move(scene));
    return capture.render({projectorImage}, seed);
}

SurfaceDetected captureAndDetect(const SurfaceCalibration& c) {
    const auto t0 = std::chrono::steady_clock::now();
    SurfaceDetected d;
    cv::Mat image;
    try {
        if (c.fd || !c.path.empty()) {
            const std::string bytes = c.fd ? readAll(c.fd->get(), kMaxPhotoBytes, c.label) : drivers::readFile(c.path);
            image = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data())),
                                 cv::IMREAD_COLOR);
            if (image.empty()) throw std::runtime_error(c.label + ": not an image OpenCV can decode");
        } else {
            image = renderSimulatedViewerCapture(c.pattern->image, c.seed);
        }
    } catch (const std::exception& e) {
        d.error = e.what();
        return d;
    }
    d.camera = image.size();
    const vision::surface::CheckerboardDetection found = vision::surface::detectCheckerboard(image, c.pattern->inner);
    if (!found.found) {
        d.error = c.label + ": checkerboard of " + std::to_string(c.pattern->inner.width) + "x" +
                  std::to_string(c.pattern->inner.height) + " inner corners not found: " + found.reason;
    } else {
        d.corners = found.corners;
    }
    d.ms = msSince(t0);
    return d;
}

SurfaceStored fitAndStore(const SurfaceCalibration& c, const SurfaceDetected& d) {
    const auto t0 = std::chrono::steady_clock::now();
    SurfaceStored s;
    try {
        vision::surface::ProjectorCorners corners;
        corners.projector = c.pattern->image.size();
        corners.projected = c.pattern->corners;
        corners.seen = d.corners;
        vision::surface::SurfaceFitOptions options;
        options.maxRmsCameraPx = c.maxRmsPx;
        const vision::surface::SurfaceFit fit =
            vision::surface::fitSurface({corners}, c.pattern->inner, c.content, d.camera, options);
        if (!fit.ok) {
            s.error = c.label + ": " + fit.reason;
            return s;
        }
        const auto& m = fit.mappings.front();
        const std::string text = vision::surface::serializeWarpMap(fit.maps.front(), m.rmsCameraPx, m.rmsProjectorPx);
        // Read back before it replaces anything: what is stored is what runs.
        SurfaceMap parsed = parseSurfaceMap(text, c.mapPath);
        drivers::writeFileAtomic(c.mapPath, text);
        s.map = std::move(parsed);
        const cv::Rect2d& r = fit.targetRect;
        s.figures = {{"rms_camera_px", m.rmsCameraPx},
                     {"max_camera_px", m.maxCameraPx},
                     {"rms_projector_px", m.rmsProjectorPx},
                     {"patches", m.cellsCamFromProj},
                     {"target_rect", {r.x, r.y, r.width, r.height}}};
    } catch (const std::exception& e) {
        s.error = e.what();
        s.map.reset();
    }
    s.ms = msSince(t0);
    return s;
}

}  // namespace keystone::daemon
