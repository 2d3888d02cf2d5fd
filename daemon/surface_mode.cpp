#include "daemon/surface_mode.hpp"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

#include "daemon/dir_files.hpp"
#include "drivers/files.hpp"
#include "sim/checkerboard_capture.hpp"
#include "sim/checkerboard_cases.hpp"
#include "vision/surface/surface_fit.hpp"
#include "vision/surface/warp_map.hpp"

namespace keystone::daemon {

namespace {

// The largest photograph a client may pass (a 24 MP JPEG is some 15 MiB).
constexpr size_t kMaxPhotoBytes = size_t{256} << 20;

double msSince(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

double fitFigure(const cv::FileStorage& fs, const char* key, const std::string& origin) {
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
    map->blend = std::move(w.blend);
    m.map = std::move(map);
    m.targetRect = w.targetRect;
    m.content = w.content;
    try {
        const cv::FileStorage fs(yaml, cv::FileStorage::READ | cv::FileStorage::MEMORY);
        m.rmsCameraPx = fitFigure(fs, "fit_rms_camera_px", origin);
        m.rmsProjectorPx = fitFigure(fs, "fit_rms_projector_px", origin);
        const cv::FileNode view = fs["view"];
        if (!view.empty()) {
            // Absent in maps of other tools: made from a viewer camera.
            if (!view.isString() || (view.string() != "viewer_camera" && view.string() != "triangulated"))
                throw std::runtime_error(origin + ": view: must be \"viewer_camera\" or \"triangulated\"");
            m.view = view.string();
        }
        m.viewerDistanceM = fitFigure(fs, "viewer_distance_m", origin);
        m.rmsGapMm = fitFigure(fs, "triangulation_rms_gap_mm", origin);
    } catch (const cv::Exception& e) {
        throw std::runtime_error(origin + ": " + e.what());
    }
    m.path = origin;
    return m;
}

nlohmann::json surfaceMapJson(const SurfaceMap& m) {
    const cv::Rect2d& r = m.targetRect;
    nlohmann::json j = {{"map", m.path},
                        {"size", {m.map->mapX.cols, m.map->mapX.rows}},
                        {"content", {m.content.width, m.content.height}},
                        {"target_rect", {r.x, r.y, r.width, r.height}},
                        {"rms_camera_px", m.rmsCameraPx},
                        {"rms_projector_px", m.rmsProjectorPx},
                        {"blended", !m.map->blend.empty()},
                        {"view", m.view}};
    if (m.view == "triangulated") {
        j["viewer_distance_m"] = m.viewerDistanceM;
        j["rms_gap_mm"] = m.rmsGapMm;
    }
    return j;
}

std::string secondMapPath(const std::string& path) {
    const std::filesystem::path p(path);
    return (p.parent_path() / (p.stem().string() + ".1" + p.extension().string())).string();
}

cv::Mat renderSimulatedViewerCapture(const std::vector<cv::Mat>& projectorImages, uint64_t seed) {
    const cv::Size size = projectorImages.front().empty() ? projectorImages.back().size() : projectorImages.front().size();
    const sim::CheckerboardCapture capture(sim::viewerRigScene(size, static_cast<int>(projectorImages.size())));
    return capture.render(projectorImages, seed);
}

SurfaceDetected captureAndDetect(const SurfaceCalibration& c) {
    const auto t0 = std::chrono::steady_clock::now();
    SurfaceDetected d;
    cv::Mat image;
    try {
        if (!c.camera.empty()) {
            image = captureViewerCamera(c.camera, {1024, 768});
        } else if (c.fd || !c.path.empty()) {
            const std::string bytes = c.fd ? readAll(c.fd->get(), kMaxPhotoBytes, c.label) : drivers::readFile(c.path);
            image = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data())),
                                 cv::IMREAD_COLOR);
            if (image.empty()) throw std::runtime_error(c.label + ": not an image OpenCV can decode");
        } else {
            std::vector<cv::Mat> shown(static_cast<size_t>(c.projectors));
            shown[static_cast<size_t>(c.lit)] = c.pattern->image;
            image = renderSimulatedViewerCapture(shown, c.seed + static_cast<uint64_t>(c.lit));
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

SurfaceStored fitAndStore(const SurfaceCalibration& c, const std::vector<SurfaceDetected>& detected) {
    const auto t0 = std::chrono::steady_clock::now();
    SurfaceStored s;
    try {
        std::vector<vision::surface::ProjectorCorners> corners;
        for (const SurfaceDetected& d : detected) {
            vision::surface::ProjectorCorners p;
            p.projector = c.pattern->image.size();
            p.projected = c.pattern->corners;
            p.seen = d.corners;
            corners.push_back(std::move(p));
        }
        vision::surface::SurfaceFitOptions options;
        options.maxRmsCameraPx = c.maxRmsPx;
        options.extendBeyondGrid = c.extend;
        const vision::surface::SurfaceFit fit =
            vision::surface::fitSurface(corners, c.pattern->inner, c.content, detected.front().camera, options);
        if (!fit.ok) {
            s.error = c.label + ": " + fit.reason;
            return s;
        }
        // Every map is serialised and read back before anything is
        // replaced: what is stored is what runs.
        std::vector<std::string> texts, paths;
        std::vector<SurfaceMap> parsed;
        for (size_t i = 0; i < fit.maps.size(); ++i) {
            const auto& m = fit.mappings[i];
            const std::optional<SurfaceViewer>& viewer = detected[i].viewer;
            texts.push_back(vision::surface::serializeWarpMap(
                fit.maps[i], m.rmsCameraPx, m.rmsProjectorPx, [&viewer](cv::FileStorage& fs) {
                    fs << "view" << (viewer ? "triangulated" : "viewer_camera");
                    if (!viewer) return;
                    // Where the map is right from, in the board camera's frame.
                    cv::Mat K, R, centre;
                    cv::eigen2cv(viewer->K, K);
                    cv::eigen2cv(viewer->R, R);
                    cv::eigen2cv(viewer->centre, centre);
                    fs << "viewer_distance_m" << viewer->distanceM << "viewer_matrix" << K << "viewer_R" << R
                       << "viewer_centre" << centre << "triangulation_rms_gap_mm" << viewer->rmsGapMm;
                }));
            paths.push_back(i == 0 ? c.mapPath : secondMapPath(c.mapPath));
            parsed.push_back(parseSurfaceMap(texts.back(), paths.back()));
        }
        for (size_t i = texts.size(); i-- > 0;) drivers::writeFileAtomic(paths[i], texts[i]);
        s.map = std::move(parsed[0]);
        if (parsed.size() > 1) s.secondMap = std::move(parsed[1]);
        const cv::Rect2d& r = fit.targetRect;
        const auto& m = fit.mappings.front();
        s.figures = {{"rms_camera_px", m.rmsCameraPx},
                     {"max_camera_px", m.maxCameraPx},
                     {"rms_projector_px", m.rmsProjectorPx},
                     {"patches", m.cellsCamFromProj},
                     {"target_rect", {r.x, r.y, r.width, r.height}},
                     {"view", detected.front().viewer ? "triangulated" : "viewer_camera"}};
        if (!fit.extensions.empty()) {
            const auto& e = fit.extensions.front();
            s.figures["extended_px"] = e.px;
            s.figures["ring_rms_camera_px"] = e.ringRmsPx;
            if (!e.reason.empty()) s.figures["not_extended"] = e.reason;
        }
        if (const auto& viewer = detected.front().viewer) {
            s.figures["viewer_distance_m"] = viewer->distanceM;
            s.figures["viewer_centre"] = {viewer->centre.x(), viewer->centre.y(), viewer->centre.z()};
            s.figures["rms_gap_mm"] = viewer->rmsGapMm;
            s.figures["board_corners"] = viewer->boardCorners;
        }
        if (fit.mappings.size() > 1) {
            nlohmann::json each = nlohmann::json::array();
            for (size_t i = 0; i < fit.mappings.size(); ++i) {
                const auto& f = fit.mappings[i];
                each.push_back({{"map", paths[i]},
                                {"rms_camera_px", f.rmsCameraPx},
                                {"max_camera_px", f.maxCameraPx},
                                {"rms_projector_px", f.rmsProjectorPx},
                                {"patches", f.cellsCamFromProj}});
            }
            s.figures["projectors"] = std::move(each);
        }
    } catch (const std::exception& e) {
        s.error = e.what();
        s.map.reset();
        s.secondMap.reset();
    }
    s.ms = msSince(t0);
    return s;
}

}  // namespace keystone::daemon
