#include "vision/surface/mapping.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace keystone::vision::surface {

SurfaceMapping fitSurfaceMapping(const std::vector<Eigen::Vector2d>& projector,
                                 const std::vector<Eigen::Vector2d>& camera, cv::Size inner,
                                 const BezierFitOptions& options) {
    if (inner.width < 2 || inner.height < 2) throw std::invalid_argument("surface mapping needs a grid of at least 2x2 corners");
    const size_t n = static_cast<size_t>(inner.area());
    if (projector.size() != n || camera.size() != n)
        throw std::invalid_argument("surface mapping: " + std::to_string(projector.size()) + " projector and " +
                                    std::to_string(camera.size()) + " camera corners for a " +
                                    std::to_string(inner.width) + "x" + std::to_string(inner.height) + " grid");
    BezierFitOptions o = options;
    // Fewer corners than a bicubic patch needs: lower the degree.
    o.degree = std::min({o.degree, inner.width - 1, inner.height - 1});
    SurfaceMapping m;
    m.inner = inner;
    m.projectorCorners = projector;
    m.cameraCorners = camera;
    const BezierFit inv = fitRationalBezierAuto(projector, camera, o);
    const BezierFit fwd = fitRationalBezierAuto(camera, projector, o);
    m.camFromProj = inv.map;
    m.projFromCam = fwd.map;
    m.rmsCameraPx = inv.rmsPx;
    m.maxCameraPx = inv.maxPx;
    m.rmsProjectorPx = fwd.rmsPx;
    m.maxProjectorPx = fwd.maxPx;
    m.cellsCamFromProj = inv.map.layout().cellsX;
    m.cellsProjFromCam = fwd.map.layout().cellsX;
    return m;
}

std::vector<Eigen::Vector2d> cameraOutline(const SurfaceMapping& m, double stepPx, double extendPx) {
    const int cols = m.inner.width, rows = m.inner.height;
    const auto corner = [&](int c, int r) { return m.projectorCorners[static_cast<size_t>(r * cols + c)]; };
    // The four outer corners in projector px, pushed out along the grid's
    // diagonals by extendPx (the grid is near-rectangular in projector px).
    Eigen::Vector2d quad[4] = {corner(0, 0), corner(cols - 1, 0), corner(cols - 1, rows - 1), corner(0, rows - 1)};
    const Eigen::Vector2d centre = (quad[0] + quad[1] + quad[2] + quad[3]) / 4;
    if (extendPx != 0) {
        for (auto& q : quad) {
            const Eigen::Vector2d d = q - centre;
            q += Eigen::Vector2d(d.x() > 0 ? extendPx : -extendPx, d.y() > 0 ? extendPx : -extendPx);
        }
    }
    std::vector<Eigen::Vector2d> out;
    for (int side = 0; side < 4; ++side) {
        const Eigen::Vector2d a = quad[side], b = quad[(side + 1) % 4];
        const int steps = std::max(1, static_cast<int>(std::ceil((b - a).norm() / stepPx)));
        for (int i = 0; i < steps; ++i) out.push_back(m.camFromProj(a + (b - a) * (static_cast<double>(i) / steps)));
    }
    return out;
}

}  // namespace keystone::vision::surface
