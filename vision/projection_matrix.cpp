#include "vision/projection_matrix.hpp"

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace keystone::vision {

namespace {

// Hartley conditioning: a similarity moving the centroid to the origin and
// the mean distance from it to sqrt(dim). Returned as the (dim+1)^2 matrix.
template <int Dim>
Eigen::Matrix<double, Dim + 1, Dim + 1> conditioning(std::span<const Eigen::Matrix<double, Dim, 1>> pts) {
    Eigen::Matrix<double, Dim, 1> c = Eigen::Matrix<double, Dim, 1>::Zero();
    for (const auto& p : pts) c += p;
    c /= static_cast<double>(pts.size());
    double mean = 0;
    for (const auto& p : pts) mean += (p - c).norm();
    mean /= static_cast<double>(pts.size());
    const double s = mean > 0 ? std::sqrt(static_cast<double>(Dim)) / mean : 1.0;
    Eigen::Matrix<double, Dim + 1, Dim + 1> T = Eigen::Matrix<double, Dim + 1, Dim + 1>::Identity();
    T.template topLeftCorner<Dim, Dim>() *= s;
    T.template topRightCorner<Dim, 1>() = -s * c;
    return T;
}

}  // namespace

Eigen::Matrix<double, 3, 4> estimateProjectionMatrix(std::span<const Eigen::Vector3d> X,
                                                     std::span<const Eigen::Vector2d> x) {
    if (X.size() != x.size() || X.size() < 6)
        throw std::invalid_argument("estimateProjectionMatrix needs at least 6 correspondences");
    const Eigen::Matrix4d T3 = conditioning<3>(X);
    const Eigen::Matrix3d T2 = conditioning<2>(x);
    const auto n = static_cast<Eigen::Index>(X.size());

    // For x ~ G X, x cross (G X) = 0 gives two independent rows per point
    // in the 12 entries of G (row-major):
    //   [ 0^T      -w X^T    v X^T ]
    //   [ w X^T     0^T     -u X^T ]
    // in conditioned coordinates (w = 1 after conditioning of x = (u, v, 1)).
    Eigen::MatrixXd A(2 * n, 12);
    for (Eigen::Index i = 0; i < n; ++i) {
        const auto k = static_cast<size_t>(i);
        const Eigen::Vector4d P = T3 * X[k].homogeneous();
        const Eigen::Vector3d p = T2 * x[k].homogeneous();
        A.row(2 * i) << Eigen::RowVector4d::Zero(), -p.z() * P.transpose(), p.y() * P.transpose();
        A.row(2 * i + 1) << p.z() * P.transpose(), Eigen::RowVector4d::Zero(), -p.x() * P.transpose();
    }
    // The null vector: the right singular vector of the smallest singular
    // value (least squares for noisy points). Only V is needed.
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
    const Eigen::Matrix<double, 12, 1> g = svd.matrixV().col(11);
    Eigen::Matrix<double, 3, 4> Gn;
    Gn << g(0), g(1), g(2), g(3), g(4), g(5), g(6), g(7), g(8), g(9), g(10), g(11);

    // Undo the conditioning: x_n = T2 x, X_n = T3 X, x_n ~ Gn X_n  =>  x ~ T2^-1 Gn T3 X.
    Eigen::Matrix<double, 3, 4> G = T2.inverse() * Gn * T3;

    // Scale: G = Kp [R | t] has third row [r3^T, t3] with |r3| = 1, and
    // r3 . X + t3 is the depth in the projector, positive for every point seen.
    G /= G.block<1, 3>(2, 0).norm();
    double w = 0;
    for (const auto& P : X) w += G.row(2).dot(P.homogeneous());
    if (w < 0) G = -G;
    return G;
}

ProjectionDecomposition decomposeProjectionMatrix(const Eigen::Matrix<double, 3, 4>& G) {
    // RQ of M = G(:, 0:3) from Eigen's QR: with the exchange matrix P
    // (ones on the anti-diagonal, P = P^T = P^-1), take QR of (P M)^T = Q U:
    //   M = P U^T Q^T = (P U^T P) (P Q^T),
    // where P U^T P is upper triangular (U^T is lower; P reverses rows and
    // columns) and P Q^T is orthogonal.
    Eigen::Matrix<double, 3, 4> Gs = G;
    // G is homogeneous: flip its sign so that det M > 0 and R is proper.
    if (Gs.leftCols<3>().determinant() < 0) Gs = -Gs;
    const Eigen::Matrix3d M = Gs.leftCols<3>();
    Eigen::Matrix3d P = Eigen::Matrix3d::Zero();
    P(0, 2) = P(1, 1) = P(2, 0) = 1;
    Eigen::HouseholderQR<Eigen::Matrix3d> qr((P * M).transpose());
    const Eigen::Matrix3d Q = qr.householderQ();
    const Eigen::Matrix3d U = qr.matrixQR().triangularView<Eigen::Upper>();
    Eigen::Matrix3d K = P * U.transpose() * P;
    Eigen::Matrix3d R = P * Q.transpose();
    // Make K's diagonal positive: K R = (K D)(D R) for D = diag(+-1). With
    // det M > 0 and det K > 0 afterwards, det R = +1.
    for (int i = 0; i < 3; ++i) {
        if (K(i, i) < 0) {
            K.col(i) = -K.col(i);
            R.row(i) = -R.row(i);
        }
    }
    // G = lambda K [R | t] with lambda = K(2,2) before normalising K.
    const Eigen::Vector3d t = K.triangularView<Eigen::Upper>().solve(Gs.col(3));
    K /= K(2, 2);
    K(1, 0) = K(2, 0) = K(2, 1) = 0;
    return {K, R, t};
}

double reprojectionRms(const Eigen::Matrix<double, 3, 4>& G, std::span<const Eigen::Vector3d> X,
                       std::span<const Eigen::Vector2d> x) {
    if (X.size() != x.size()) throw std::invalid_argument("reprojectionRms: sizes differ");
    if (X.empty()) return 0;
    double sum = 0;
    for (size_t i = 0; i < X.size(); ++i) {
        const Eigen::Vector3d p = G * X[i].homogeneous();
        sum += (p.head<2>() / p.z() - x[i]).squaredNorm();
    }
    return std::sqrt(sum / static_cast<double>(X.size()));
}

std::vector<size_t> robustInliers(const Eigen::Matrix<double, 3, 4>& G, std::span<const Eigen::Vector3d> X,
                                  std::span<const Eigen::Vector2d> x) {
    if (X.size() != x.size()) throw std::invalid_argument("robustInliers: sizes differ");
    if (X.empty()) return {};
    std::vector<double> err(X.size());
    for (size_t i = 0; i < X.size(); ++i) {
        const Eigen::Vector3d p = G * X[i].homogeneous();
        err[i] = (p.head<2>() / p.z() - x[i]).norm();
    }
    std::vector<double> sorted = err;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
    const double cut = std::max(3.0, 4 * 1.4826 * sorted[sorted.size() / 2]);
    std::vector<size_t> keep;
    for (size_t i = 0; i < X.size(); ++i)
        if (err[i] <= cut) keep.push_back(i);
    return keep;
}

}  // namespace keystone::vision
