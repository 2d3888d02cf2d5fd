#include "vision/region.hpp"

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <cmath>
#include <stdexcept>

namespace keystone::vision {

namespace {

constexpr int kResiduals = 17;  // 4 corners x (2 camera + 2 projector) + 1 co-planarity
using Params = Eigen::Matrix<double, 12, 1>;
using Residuals = Eigen::Matrix<double, kResiduals, 1>;
using Jacobian = Eigen::Matrix<double, kResiduals, 12>;

// The projector corners are the pixels the projector drew, exact; only the
// camera corners are measured. Their residuals are weighted up so that the
// corners stay on the projector rays and the measured camera error is what
// the refinement redistributes.
constexpr double kProjectorWeight = 10.0;

// Step 1: the corner as the point where the camera ray through x_c and the
// projector ray through x_p meet. Each image gives two rows (x * p3 - p1,
// y * p3 - p2 for projection rows p1..p3); rows are scaled to unit norm so
// that neither device dominates merely by the size of its numbers.
Eigen::Vector3d triangulate(const Eigen::Matrix<double, 3, 4>& Pc, const Eigen::Matrix<double, 3, 4>& Pp,
                            const Eigen::Vector2d& xc, const Eigen::Vector2d& xp) {
    Eigen::Matrix4d A;
    A.row(0) = xc.x() * Pc.row(2) - Pc.row(0);
    A.row(1) = xc.y() * Pc.row(2) - Pc.row(1);
    A.row(2) = xp.x() * Pp.row(2) - Pp.row(0);
    A.row(3) = xp.y() * Pp.row(2) - Pp.row(1);
    for (int i = 0; i < 4; ++i) A.row(i).normalize();
    Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
    const Eigen::Vector4d X = svd.matrixV().col(3);
    return X.head<3>() / X(3);
}

// Step 2's objective. Every residual is in pixels, so that noise-free input
// has a zero at the true corners and the weights compare like with like:
//  - reprojection of each corner into the camera and (weighted by
//    kProjectorWeight) into the projector;
//  - the co-planarity residual. det[X1-X0, X2-X0, X3-X0] is six times the
//    volume of the tetrahedron of the corners, symmetric in them up to sign.
//    Since det[X1-X0, X2-X0, X3-X0] = det[X2-X0, X3-X1, X1-X0], dividing by
//    |(X2-X0) x (X3-X1)| gives the distance between the two diagonals of the
//    quad, in metres: zero exactly when the corners are co-planar (the
//    diagonals of a planar convex quad meet). Multiplied by f / z (camera
//    focal length over mean depth) it becomes the pixel size of that gap.
struct Objective {
    Eigen::Matrix3d K;
    Eigen::Matrix<double, 3, 4> G;
    Quad2 cam, proj;
    double weight;
    double projectorWeight;
    double focal;

    Residuals operator()(const Params& p) const {
        Residuals r;
        double zsum = 0;
        for (int i = 0; i < 4; ++i) {
            const Eigen::Vector3d X = p.segment<3>(3 * i);
            const Eigen::Vector3d c = K * X;
            const Eigen::Vector3d q = G * X.homogeneous();
            r.segment<2>(4 * i) = c.head<2>() / c.z() - cam[static_cast<size_t>(i)];
            r.segment<2>(4 * i + 2) = projectorWeight * (q.head<2>() / q.z() - proj[static_cast<size_t>(i)]);
            zsum += X.z();
        }
        const Eigen::Vector3d X0 = p.segment<3>(0), X1 = p.segment<3>(3), X2 = p.segment<3>(6),
                              X3 = p.segment<3>(9);
        Eigen::Matrix3d D;
        D << X1 - X0, X2 - X0, X3 - X0;
        const double cross = (X2 - X0).cross(X3 - X1).norm();
        const double gap = cross > 0 ? D.determinant() / cross : 0.0;
        r(16) = weight * gap * focal / (zsum / 4);
        return r;
    }
};

// Central differences: the residuals are smooth and cheap, and a zero of
// the residual stays a fixed point of Gauss-Newton whatever the Jacobian's
// small errors (they change only the rate of convergence).
Jacobian numericJacobian(const Objective& f, const Params& p) {
    Jacobian J;
    for (int j = 0; j < 12; ++j) {
        const double h = 1e-6 * std::max(1.0, std::abs(p(j)));
        Params a = p, b = p;
        a(j) += h;
        b(j) -= h;
        J.col(j) = (f(a) - f(b)) / (2 * h);
    }
    return J;
}

}  // namespace

Quad3 triangulateCorners(const ProCamPair& pair, const Quad2& camCorners, const Quad2& projCorners) {
    Eigen::Matrix<double, 3, 4> Pc = Eigen::Matrix<double, 3, 4>::Zero();
    Pc.leftCols<3>() = pair.camera.K;
    const Eigen::Matrix<double, 3, 4> G = pair.G();
    Quad3 out;
    for (size_t i = 0; i < 4; ++i) out[i] = triangulate(Pc, G, camCorners[i], projCorners[i]);
    return out;
}

Region3D recoverRegion(const ProCamPair& pair, const Quad2& camCorners, const Quad2& projCorners,
                       double coplanarityWeight) {
    const Eigen::Matrix<double, 3, 4> G = pair.G();
    const Quad3 start = triangulateCorners(pair, camCorners, projCorners);
    Params p;
    for (size_t i = 0; i < 4; ++i) p.segment<3>(3 * static_cast<Eigen::Index>(i)) = start[i];

    const Objective f{pair.camera.K, G, camCorners, projCorners, coplanarityWeight, kProjectorWeight,
                      std::sqrt(pair.camera.K(0, 0) * pair.camera.K(1, 1))};

    // Levenberg-Marquardt from the per-corner solution: 12 unknowns, 17
    // residuals; damping lambda * diag(J^T J) guards the steps while the
    // start is far, and shrinks to Gauss-Newton near the minimum.
    Residuals r = f(p);
    double cost = r.squaredNorm();
    double lambda = 1e-3;
    for (int iter = 0; iter < 50 && cost > 0; ++iter) {
        const Jacobian J = numericJacobian(f, p);
        const Eigen::Matrix<double, 12, 12> JtJ = J.transpose() * J;
        const Params g = J.transpose() * r;
        bool improved = false;
        for (int tries = 0; tries < 10 && !improved; ++tries) {
            Eigen::Matrix<double, 12, 12> A = JtJ;
            A.diagonal() *= 1 + lambda;
            const Params step = A.ldlt().solve(-g);
            const Params trial = p + step;
            const Residuals rt = f(trial);
            const double ct = rt.squaredNorm();
            if (std::isfinite(ct) && ct < cost) {
                const bool converged = step.norm() < 1e-13 * (1 + p.norm()) || cost - ct < 1e-18 * cost;
                p = trial;
                r = rt;
                cost = ct;
                lambda = std::max(lambda / 10, 1e-12);
                improved = true;
                if (converged) iter = 50;
            } else {
                lambda *= 10;
            }
        }
        if (!improved) break;
    }

    Region3D out;
    for (size_t i = 0; i < 4; ++i) out.corners[i] = p.segment<3>(3 * static_cast<Eigen::Index>(i));
    out.plane = fitPlane(out.corners);
    return out;
}

Plane fitPlane(std::span<const Eigen::Vector3d> points) {
    if (points.size() < 3) throw std::invalid_argument("fitPlane needs at least 3 points");
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& X : points) c += X;
    c /= static_cast<double>(points.size());
    // The normal minimises sum ((X - c) . n)^2: the eigenvector of the
    // scatter matrix with the smallest eigenvalue (= smallest singular
    // vector of the centred points).
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    for (const auto& X : points) S += (X - c) * (X - c).transpose();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(S, Eigen::ComputeFullV);
    Plane plane;
    plane.n = svd.matrixV().col(2).normalized();
    plane.d = plane.n.dot(c);
    if (plane.d < 0) {
        plane.n = -plane.n;
        plane.d = -plane.d;
    }
    return plane;
}

}  // namespace keystone::vision
