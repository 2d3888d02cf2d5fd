#include "vision/surface/surface_fit.hpp"

#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "vision/surface/blend.hpp"
#include "vision/surface/display_area.hpp"

namespace keystone::vision::surface {

namespace {

std::vector<Eigen::Vector2d> toEigen(const std::vector<cv::Point2d>& pts) {
    std::vector<Eigen::Vector2d> out;
    out.reserve(pts.size());
    for (const auto& p : pts) out.emplace_back(p.x, p.y);
    return out;
}

}  // namespace

SurfaceFit fitSurface(const std::vector<ProjectorCorners>& projectors, cv::Size inner, cv::Size content,
                      cv::Size camera, const SurfaceFitOptions& options) {
    SurfaceFit fit;
    if (projectors.empty()) {
        fit.reason = "no projectors";
        return fit;
    }
    for (size_t i = 0; i < projectors.size(); ++i) {
        const auto& p = projectors[i];
        const size_t need = static_cast<size_t>(inner.area());
        if (p.projected.size() != need || p.seen.size() != need) {
            fit.reason = "projector " + std::to_string(i) + ": " + std::to_string(p.seen.size()) + " corners seen and " +
                         std::to_string(p.projected.size()) + " projected, the grid has " + std::to_string(need);
            return fit;
        }
        SurfaceMapping m = fitSurfaceMapping(toEigen(p.projected), toEigen(p.seen), inner, options.bezier);
        if (!(m.rmsCameraPx <= options.maxRmsCameraPx)) {
            char text[160];
            std::snprintf(text, sizeof text, "projector %zu: fit too poor (%.2f camera px RMS at the corners, at most %.2f)",
                          i, m.rmsCameraPx, options.maxRmsCameraPx);
            fit.reason = text;
            return fit;
        }
        fit.mappings.push_back(std::move(m));
    }
    std::vector<double> extendPx(fit.mappings.size(), 0.0);
    if (options.extendBeyondGrid && projectors.size() == 1) {
        // (Several projectors keep to their grids: the blend masks share the
        // light inside the coverages the grids outline.)
        fit.extensions.push_back(gridExtension(fit.mappings[0], projectors[0].projector, options.bezier));
        extendPx[0] = fit.extensions[0].px;
    }
    std::vector<std::vector<Eigen::Vector2d>> outlines;
    for (size_t i = 0; i < fit.mappings.size(); ++i) outlines.push_back(cameraOutline(fit.mappings[i], 4, extendPx[i]));
    fit.targetRect = largestAspectRect(outlines, static_cast<double>(content.width) / content.height, options.cellPx);
    if (fit.targetRect.width < 2 || fit.targetRect.height < 2) {
        fit.reason = "no room for the content inside the coverage";
        return fit;
    }
    for (size_t i = 0; i < projectors.size(); ++i)
        fit.maps.push_back(makeWarpMap(fit.mappings[i], fit.targetRect, content, projectors[i].projector, extendPx[i]));
    if (projectors.size() > 1) {
        std::vector<cv::Size> sizes;
        for (const auto& p : projectors) sizes.push_back(p.projector);
        fit.blend = makeBlendMasks(fit.mappings, sizes, camera);
        for (size_t i = 0; i < fit.maps.size(); ++i) fit.maps[i].blend = fit.blend[i];
    }
    fit.ok = true;
    return fit;
}

cv::Mat drawSurfaceFit(const cv::Mat& capture, const SurfaceFit& fit) {
    cv::Mat out;
    if (capture.channels() == 1) cv::cvtColor(capture, out, cv::COLOR_GRAY2BGR);
    else out = capture.clone();
    constexpr int kShift = 4;
    const auto pt = [](const Eigen::Vector2d& p) {
        return cv::Point(static_cast<int>(std::lround(p.x() * (1 << kShift))), static_cast<int>(std::lround(p.y() * (1 << kShift))));
    };
    for (const auto& m : fit.mappings) {
        const int cols = m.inner.width, rows = m.inner.height;
        const auto corner = [&](int c, int r) { return m.projectorCorners[static_cast<size_t>(r * cols + c)]; };
        // The mesh: R^-1 along every grid line, 8 steps per square.
        for (int r = 0; r < rows; ++r)
            for (int c = 0; c + 1 < cols; ++c)
                for (int s = 0; s < 8; ++s)
                    cv::line(out, pt(m.camFromProj(corner(c, r) + (corner(c + 1, r) - corner(c, r)) * (s / 8.0))),
                             pt(m.camFromProj(corner(c, r) + (corner(c + 1, r) - corner(c, r)) * ((s + 1) / 8.0))),
                             cv::Scalar(255, 120, 0), 1, cv::LINE_AA, kShift);
        for (int c = 0; c < cols; ++c)
            for (int r = 0; r + 1 < rows; ++r)
                for (int s = 0; s < 8; ++s)
                    cv::line(out, pt(m.camFromProj(corner(c, r) + (corner(c, r + 1) - corner(c, r)) * (s / 8.0))),
                             pt(m.camFromProj(corner(c, r) + (corner(c, r + 1) - corner(c, r)) * ((s + 1) / 8.0))),
                             cv::Scalar(255, 120, 0), 1, cv::LINE_AA, kShift);
        std::vector<cv::Point> outline;
        for (const auto& p : cameraOutline(m)) outline.push_back(pt(p));
        cv::polylines(out, std::vector<std::vector<cv::Point>>{outline}, true, cv::Scalar(0, 220, 0), 2, cv::LINE_AA, kShift);
        for (const auto& c : m.cameraCorners) cv::circle(out, pt(c), 2 << kShift, cv::Scalar(0, 230, 255), 1, cv::LINE_AA, kShift);
    }
    if (!fit.targetRect.empty())
        cv::rectangle(out, pt({fit.targetRect.x, fit.targetRect.y}), pt({fit.targetRect.br().x, fit.targetRect.br().y}),
                      cv::Scalar(0, 0, 255), 2, cv::LINE_AA, kShift);
    return out;
}

}  // namespace keystone::vision::surface
