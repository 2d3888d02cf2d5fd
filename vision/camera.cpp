#include "vision/camera.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <limits>

namespace keystone::vision {

namespace {

// Distortion of normalised coordinates (x, y), OpenCV's model.
Eigen::Vector2d distortNormalised(const Distortion& k, const Eigen::Vector2d& p) {
    const double x = p.x(), y = p.y();
    const double r2 = x * x + y * y;
    const double radial = 1 + r2 * (k.k1 + r2 * (k.k2 + r2 * k.k3));
    return {x * radial + 2 * k.p1 * x * y + k.p2 * (r2 + 2 * x * x),
            y * radial + k.p1 * (r2 + 2 * y * y) + 2 * k.p2 * x * y};
}

// Jacobian of distortNormalised, for the Newton inverse.
Eigen::Matrix2d distortJacobian(const Distortion& k, const Eigen::Vector2d& p) {
    const double x = p.x(), y = p.y();
    const double r2 = x * x + y * y;
    const double radial = 1 + r2 * (k.k1 + r2 * (k.k2 + r2 * k.k3));
    const double dradial = k.k1 + r2 * (2 * k.k2 + 3 * r2 * k.k3);  // d radial / d r2
    Eigen::Matrix2d J;
    J(0, 0) = radial + x * dradial * 2 * x + 2 * k.p1 * y + k.p2 * 6 * x;
    J(0, 1) = x * dradial * 2 * y + 2 * k.p1 * x + k.p2 * 2 * y;
    J(1, 0) = y * dradial * 2 * x + k.p1 * 2 * x + 2 * k.p2 * y;
    J(1, 1) = radial + y * dradial * 2 * y + k.p1 * 6 * y + 2 * k.p2 * x;
    return J;
}

Eigen::Vector2d toNormalised(const Eigen::Matrix3d& K, const Eigen::Vector2d& px) {
    // K is upper triangular: invert it in closed form (skew kept).
    const double y = (px.y() - K(1, 2)) / K(1, 1);
    const double x = (px.x() - K(0, 2) - K(0, 1) * y) / K(0, 0);
    return {x, y};
}

Eigen::Vector2d toPixel(const Eigen::Matrix3d& K, const Eigen::Vector2d& n) {
    return {K(0, 0) * n.x() + K(0, 1) * n.y() + K(0, 2), K(1, 1) * n.y() + K(1, 2)};
}

}  // namespace

Eigen::Vector2d CameraModel::distort(const Eigen::Vector2d& undistorted) const {
    if (distortion.isZero()) return undistorted;
    return toPixel(K, distortNormalised(distortion, toNormalised(K, undistorted)));
}

Eigen::Vector2d CameraModel::undistort(const Eigen::Vector2d& distorted) const {
    if (distortion.isZero()) return distorted;
    const Eigen::Vector2d target = toNormalised(K, distorted);
    Eigen::Vector2d p = target;
    for (int i = 0; i < 20; ++i) {
        const Eigen::Vector2d r = distortNormalised(distortion, p) - target;
        if (r.squaredNorm() < 1e-26) break;
        p -= distortJacobian(distortion, p).lu().solve(r);
    }
    return toPixel(K, p);
}

Eigen::Vector2d CameraModel::projectUndistorted(const Eigen::Vector3d& X) const {
    const Eigen::Vector3d x = K * X;
    return x.head<2>() / x.z();
}

Eigen::Vector3d CameraModel::rayUndistorted(const Eigen::Vector2d& undistorted) const {
    const Eigen::Vector2d n = toNormalised(K, undistorted);
    return Eigen::Vector3d(n.x(), n.y(), 1.0).normalized();
}

Eigen::Vector3d CameraModel::ray(const Eigen::Vector2d& distorted) const {
    return rayUndistorted(undistort(distorted));
}

double Plane::intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const {
    const double denom = n.dot(dir);
    if (std::abs(denom) < 1e-12) return std::numeric_limits<double>::infinity();
    return (d - n.dot(origin)) / denom;
}

Eigen::Matrix<double, 3, 4> ProCamPair::G() const {
    Eigen::Matrix<double, 3, 4> Rt;
    Rt << R, t;
    return projector.K * Rt;
}

Eigen::Vector2d ProCamPair::projectToProjector(const Eigen::Vector3d& X_c) const {
    const Eigen::Vector3d x = projector.K * (R * X_c + t);
    return x.head<2>() / x.z();
}

bool ProCamPair::castProjectorRay(const Eigen::Vector2d& xp, const Plane& plane, Eigen::Vector3d* X_c) const {
    // Ray in the projector frame, expressed in the camera frame.
    const Eigen::Vector3d dir_p = projector.K.inverse() * Eigen::Vector3d(xp.x(), xp.y(), 1.0);
    const Eigen::Vector3d dir_c = R.transpose() * dir_p;
    const double s = plane.intersect(projectorCentre(), dir_c);
    if (!(s > 0) || !std::isfinite(s)) return false;
    *X_c = projectorCentre() + s * dir_c;
    return true;
}

}  // namespace keystone::vision
