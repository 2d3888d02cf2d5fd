#include "vision/surface/extension.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace keystone::vision::surface {

GridExtension gridExtension(const SurfaceMapping& m, cv::Size projector, const BezierFitOptions& fit,
                            const GridExtensionOptions& options) {
    GridExtension e;
    const int cols = m.inner.width, rows = m.inner.height;
    if (cols < 6 || rows < 6) {
        e.reason = "a grid under 6x6 corners leaves too few to test the extrapolation";
        return e;
    }
    const auto at = [&](int c, int r) { return static_cast<size_t>(r * cols + c); };
    std::vector<Eigen::Vector2d> innerProj, innerCam;
    for (int r = 1; r + 1 < rows; ++r)
        for (int c = 1; c + 1 < cols; ++c) {
            innerProj.push_back(m.projectorCorners[at(c, r)]);
            innerCam.push_back(m.cameraCorners[at(c, r)]);
        }
    // The inner grid's own map, R^-1 only (the ring is predicted in camera
    // px). The denominator, the rational part that carries the perspective
    // (global, smooth), is the full fit's as it is over the inner grid; the
    // control points, which carry the surface's shape, are fitted to the
    // inner corners alone. Refitted freely, the weights of a grid short of
    // its ring follow the corners' noise and the denominator, positive over
    // the grid, can come near zero one square beyond it: with the noise of
    // triangulated corners a 14x7 refit missed its ring by 2 to 60 px RMS
    // where the full fit held within about 1 px.
    const BezierLayout& full = m.camFromProj.layout();
    Eigen::Vector2d lo = innerProj.front(), hi = innerProj.front();
    for (const auto& p : innerProj) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
    BezierLayout layout = full;
    layout.domain = cv::Rect2d(lo.x() - 0.5, lo.y() - 0.5, hi.x() - lo.x() + 1, hi.y() - lo.y() + 1);
    layout.degU = std::min(full.degU, cols - 3);
    layout.degV = std::min(full.degV, rows - 3);
    while ((layout.cellsX > 1 || layout.cellsY > 1) &&
           innerProj.size() < static_cast<size_t>(layout.cellsX * layout.cellsY * std::max(fit.minPointsPerCell, 1))) {
        layout.cellsX = std::max(1, layout.cellsX - 1);
        layout.cellsY = std::max(1, layout.cellsY - 1);
    }
    const RationalBezierMap inner =
        fitRationalBezierWithDenominator(innerProj, innerCam, layout, m.camFromProj, fit).map;
    double sum = 0;
    int n = 0;
    for (int r = 0; r < rows; ++r)
        for (int c = 0; c < cols; ++c) {
            if (r != 0 && r != rows - 1 && c != 0 && c != cols - 1) continue;
            const double d = (inner(m.projectorCorners[at(c, r)]) - m.cameraCorners[at(c, r)]).norm();
            sum += d * d;
            e.ringMaxPx = std::max(e.ringMaxPx, d);
            ++n;
        }
    e.ringRmsPx = std::sqrt(sum / n);
    if (!(e.ringRmsPx <= options.maxRingRmsPx && e.ringMaxPx <= options.maxRingMaxPx)) {
        char text[160];
        std::snprintf(text, sizeof text,
                      "the fit without the outer ring misses it by %.2f camera px RMS (%.2f worst): it does not "
                      "extrapolate reliably",
                      e.ringRmsPx, e.ringMaxPx);
        e.reason = text;
        return e;
    }
    // One square of the grid, and no further than the projector's edge.
    const Eigen::Vector2d first = m.projectorCorners[at(0, 0)], last = m.projectorCorners[at(cols - 1, rows - 1)];
    const double squareX = (last.x() - first.x()) / (cols - 1), squareY = (last.y() - first.y()) / (rows - 1);
    e.px = std::min({squareX, squareY, first.x() + 0.5, first.y() + 0.5, projector.width - 0.5 - last.x(),
                     projector.height - 0.5 - last.y()});
    if (!(e.px > 0)) {
        e.px = 0;
        e.reason = "the grid reaches the projector image's edge";
    }
    return e;
}

}  // namespace keystone::vision::surface
