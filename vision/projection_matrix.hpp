// The seed's 3x4 projector matrix G = Kp [R | t] (seed 000, Part 1): maps a
// camera-frame 3D point to a homogeneous projector pixel.
#pragma once

#include <Eigen/Core>
#include <span>
#include <vector>

namespace keystone::vision {

// Normalised DLT: G from n >= 6 correspondences X_c (camera frame, metres)
// -> x_p (projector pixels), null vector of the 2n x 12 system by SVD, with
// Hartley conditioning of both sides. Scaled so that the last row's first
// three entries have unit norm and points in front project with w > 0.
Eigen::Matrix<double, 3, 4> estimateProjectionMatrix(std::span<const Eigen::Vector3d> X,
                                                     std::span<const Eigen::Vector2d> x);

struct ProjectionDecomposition {
    Eigen::Matrix3d K;  // upper triangular, positive diagonal, K(2,2) = 1
    Eigen::Matrix3d R;  // proper rotation
    Eigen::Vector3d t;
};

// RQ decomposition of G = K [R | t].
ProjectionDecomposition decomposeProjectionMatrix(const Eigen::Matrix<double, 3, 4>& G);

// Root-mean-square reprojection error of G over the correspondences, pixels.
double reprojectionRms(const Eigen::Matrix<double, 3, 4>& G, std::span<const Eigen::Vector3d> X,
                       std::span<const Eigen::Vector2d> x);

// The correspondences G fits robustly: the indices whose reprojection error
// is within 4 times the robust spread (1.4826 x the median error), and at
// least 3 px (a misidentified cross lands tens of pixels away).
std::vector<size_t> robustInliers(const Eigen::Matrix<double, 3, 4>& G, std::span<const Eigen::Vector3d> X,
                                  std::span<const Eigen::Vector2d> x);

}  // namespace keystone::vision
