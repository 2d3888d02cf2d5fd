#include "sim/evaluation.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "sim/scenario.hpp"
#include "vision/homography.hpp"
#include "vision/rectangle.hpp"

namespace keystone::sim {

namespace {

std::array<Eigen::Vector2d, 4> outerCorners(double W, double H) {
    return {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(W - 0.5, -0.5), Eigen::Vector2d(W - 0.5, H - 0.5),
            Eigen::Vector2d(-0.5, H - 0.5)};
}

}  // namespace

vision::TrackerConfig trackerConfigFor(const Scenario& scene) {
    vision::TrackerConfig cfg;
    cfg.greenFramePx = scene.greenFramePx;
    cfg.contentWidth = scene.content.cols;
    cfg.contentHeight = scene.content.rows;
    return cfg;
}

double cornerErrorPx(const vision::ProCamPair& pair, const vision::Plane& estimate, const vision::Plane& truth) {
    double sum = 0;
    for (const auto& xp : outerCorners(pair.projector.width, pair.projector.height)) {
        Eigen::Vector3d a, b;
        if (!pair.castProjectorRay(xp, estimate, &a) || !pair.castProjectorRay(xp, truth, &b)) return 1e9;
        sum += (pair.camera.project(a) - pair.camera.project(b)).norm();
    }
    return sum / 4;
}

RectangleQuality rectangleQuality(const vision::ProCamPair& pair, const vision::Plane& truth,
                                  const Eigen::Matrix3d& prewarp, int contentWidth, int contentHeight,
                                  double marginPx) {
    RectangleQuality q;
    const auto content = outerCorners(contentWidth, contentHeight);
    std::array<Eigen::Vector3d, 4> X;
    q.insideProjector = true;
    for (size_t i = 0; i < 4; ++i) {
        const Eigen::Vector2d xp = vision::applyHomography(prewarp, content[i]);
        const double tol = 1e-6;
        if (xp.x() < -0.5 - tol || xp.y() < -0.5 - tol || xp.x() > pair.projector.width - 0.5 + tol ||
            xp.y() > pair.projector.height - 0.5 + tol)
            q.insideProjector = false;
        if (!pair.castProjectorRay(xp, truth, &X[i])) return q;
    }
    for (size_t i = 0; i < 4; ++i) {
        const Eigen::Vector3d a = X[(i + 3) % 4] - X[i], b = X[(i + 1) % 4] - X[i];
        const double angle = std::acos(std::clamp(a.dot(b) / (a.norm() * b.norm()), -1.0, 1.0)) * 180 / std::numbers::pi;
        q.maxAngleErrorDeg = std::max(q.maxAngleErrorDeg, std::abs(angle - 90));
    }
    const double w = 0.5 * ((X[1] - X[0]).norm() + (X[2] - X[3]).norm());
    const double h = 0.5 * ((X[3] - X[0]).norm() + (X[2] - X[1]).norm());
    q.aspectError = std::abs((w / h) / (static_cast<double>(contentWidth) / contentHeight) - 1);
    const double area = 0.5 * ((X[1] - X[0]).cross(X[3] - X[0]).norm() + (X[1] - X[2]).cross(X[3] - X[2]).norm());
    const auto best = vision::computeCorrection(pair, truth, contentWidth, contentHeight, marginPx);
    q.areaRatio = best && best->area > 0 ? area / best->area : 0;
    q.valid = true;
    return q;
}

}  // namespace keystone::sim
