#include "vision/surface/virtual_viewer.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace keystone::vision::surface {

Triangulation triangulateCorners(const ProCamPair& pair, const std::vector<cv::Point2d>& cameraCorners,
                                 const std::vector<cv::Point2d>& projectorCorners) {
    Triangulation t;
    if (cameraCorners.size() != projectorCorners.size() || cameraCorners.empty()) {
        t.error = "triangulation: " + std::to_string(cameraCorners.size()) + " camera and " +
                  std::to_string(projectorCorners.size()) + " projector corners";
        return t;
    }
    const Eigen::Vector3d o2 = pair.projectorCentre();
    const Eigen::Matrix3d KpInv = pair.projector.K.inverse();
    double sum = 0;
    for (size_t k = 0; k < cameraCorners.size(); ++k) {
        // Rays o1 + s d1 (camera, o1 = 0) and o2 + u d2 (projector), both in
        // the camera frame; the closest approach solves the 2x2 normal
        // equations of |o1 + s d1 - o2 - u d2|^2.
        const Eigen::Vector3d d1 = pair.camera.ray(Eigen::Vector2d(cameraCorners[k].x, cameraCorners[k].y));
        const Eigen::Vector3d d2 =
            (pair.R.transpose() * (KpInv * Eigen::Vector3d(projectorCorners[k].x, projectorCorners[k].y, 1))).normalized();
        const Eigen::Vector3d w = -o2;  // o1 - o2
        const double b = d1.dot(d2), d = d1.dot(w), e = d2.dot(w);
        const double den = 1 - b * b;
        if (!(den > 1e-8)) {
            t.error = "triangulation: corner " + std::to_string(k) + ": the camera's and projector's rays are parallel";
            t.points.clear();
            return t;
        }
        const double s = (b * e - d) / den, u = (e - b * d) / den;
        if (!(s > 0) || !(u > 0)) {
            t.error = "triangulation: corner " + std::to_string(k) + " lies behind the camera or the projector";
            t.points.clear();
            return t;
        }
        const Eigen::Vector3d p1 = s * d1, p2 = o2 + u * d2;
        t.points.push_back(0.5 * (p1 + p2));
        sum += (p1 - p2).squaredNorm();
    }
    t.rmsGapM = std::sqrt(sum / static_cast<double>(cameraCorners.size()));
    return t;
}

VirtualViewer viewerOnAxis(const std::vector<Eigen::Vector3d>& points, double distanceM, cv::Size size, double fill) {
    if (points.size() < 3 || !(distanceM > 0) || size.width <= 0 || size.height <= 0 || !(fill > 0))
        throw std::invalid_argument("viewerOnAxis: needs 3 points, a positive distance, size and fill");
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const auto& p : points) centroid += p;
    centroid /= static_cast<double>(points.size());
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    for (const auto& p : points) scatter += (p - centroid) * (p - centroid).transpose();
    // The plane's normal: the scatter's least eigenvector, turned towards
    // the board camera (at the origin).
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
    Eigen::Vector3d n = eig.eigenvectors().col(0);
    if (n.dot(-centroid) < 0) n = -n;
    VirtualViewer v;
    v.centre = centroid + distanceM * n;
    const Eigen::Vector3d z = -n;
    Eigen::Vector3d x = Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitX().dot(z) * z;
    if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitY().cross(z);
    x.normalize();
    const Eigen::Vector3d y = z.cross(x);
    v.R.row(0) = x.transpose();
    v.R.row(1) = y.transpose();
    v.R.row(2) = z.transpose();
    double spanX = 0, spanY = 0;
    for (const auto& p : points) {
        const Eigen::Vector3d q = v.R * (p - v.centre);
        if (!(q.z() > 0)) throw std::invalid_argument("viewerOnAxis: a corner lies behind the virtual viewer");
        spanX = std::max(spanX, std::abs(q.x() / q.z()));
        spanY = std::max(spanY, std::abs(q.y() / q.z()));
    }
    const double f = fill * std::min(0.5 * size.width / spanX, 0.5 * size.height / spanY);
    v.camera.width = size.width;
    v.camera.height = size.height;
    v.camera.K << f, 0, 0.5 * (size.width - 1), 0, f, 0.5 * (size.height - 1), 0, 0, 1;
    return v;
}

std::vector<cv::Point2d> viewedCorners(const VirtualViewer& viewer, const std::vector<Eigen::Vector3d>& points) {
    std::vector<cv::Point2d> out;
    out.reserve(points.size());
    for (const auto& p : points) {
        const Eigen::Vector2d q = viewer.project(p);
        out.emplace_back(q.x(), q.y());
    }
    return out;
}

}  // namespace keystone::vision::surface
