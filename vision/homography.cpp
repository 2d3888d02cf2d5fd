#include "vision/homography.hpp"

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <cmath>
#include <stdexcept>

namespace keystone::vision {

Eigen::Matrix3d planeInducedHomography(const ProCamPair& pair, const Plane& plane) {
    const Eigen::Vector3d n_p = pair.R * plane.n;
    const double d_p = plane.d + n_p.dot(pair.t);
    const Eigen::Matrix3d M = Eigen::Matrix3d::Identity() - pair.t * n_p.transpose() / d_p;
    return normaliseHomography(pair.camera.K * pair.R.transpose() * M * pair.projector.K.inverse());
}

Eigen::Matrix3d normaliseHomography(const Eigen::Matrix3d& H) {
    const double norm = H.norm();
    if (std::abs(H(2, 2)) > 1e-9 * norm) return H / H(2, 2);
    return H / norm;
}

namespace {

// Similarity that moves the points' centroid to the origin and their mean
// distance from it to sqrt(2).
Eigen::Matrix3d conditioning(std::span<const Eigen::Vector2d> pts) {
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (const auto& p : pts) c += p;
    c /= static_cast<double>(pts.size());
    double mean = 0;
    for (const auto& p : pts) mean += (p - c).norm();
    mean /= static_cast<double>(pts.size());
    const double s = mean > 0 ? std::sqrt(2.0) / mean : 1.0;
    Eigen::Matrix3d T;
    T << s, 0, -s * c.x(), 0, s, -s * c.y(), 0, 0, 1;
    return T;
}

}  // namespace

Eigen::Matrix3d homographyDLT(std::span<const Eigen::Vector2d> src, std::span<const Eigen::Vector2d> dst) {
    if (src.size() != dst.size() || src.size() < 4)
        throw std::invalid_argument("homographyDLT needs at least 4 correspondences");
    const Eigen::Matrix3d Ts = conditioning(src), Td = conditioning(dst);
    const auto n = static_cast<Eigen::Index>(src.size());
    Eigen::MatrixXd A(2 * n, 9);
    for (Eigen::Index i = 0; i < n; ++i) {
        const Eigen::Vector3d s = Ts * src[static_cast<size_t>(i)].homogeneous();
        const Eigen::Vector3d d = Td * dst[static_cast<size_t>(i)].homogeneous();
        // d x (H s) = 0: two independent rows per correspondence.
        A.row(2 * i) << 0, 0, 0, -d.z() * s.transpose(), d.y() * s.transpose();
        A.row(2 * i + 1) << d.z() * s.transpose(), 0, 0, 0, -d.x() * s.transpose();
    }
    // The null vector of A (smallest singular value); full V also for n = 4.
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
    const Eigen::Matrix<double, 9, 1> h = svd.matrixV().col(8);
    Eigen::Matrix3d Hn;
    Hn << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
    return normaliseHomography(Td.inverse() * Hn * Ts);
}

}  // namespace keystone::vision
