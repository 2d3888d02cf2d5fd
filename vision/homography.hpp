// Homographies, named by what they map (CONVENTIONS.md): H_cam_proj takes
// projector pixels to undistorted camera pixels.
#pragma once

#include <Eigen/Core>
#include <span>

#include "vision/camera.hpp"

namespace keystone::vision {

// The homography a plane induces between projector and camera pixels.
//
// A point on the plane n . X_c = d seen from the projector frame satisfies
// n_p . X_p = d_p with n_p = R n and d_p = d + n_p . t (substitute
// X_c = R^T (X_p - t)). For such points t = t (n_p . X_p) / d_p, so
//   X_c = R^T (X_p - t) = R^T (I - t n_p^T / d_p) X_p,
// and with X_p ~ Kp^-1 x_p and x_c ~ K X_c:
//   H_cam_proj = K R^T (I - t n_p^T / d_p) Kp^-1.
// Requires d_p > 0 (the plane in front of the projector).
Eigen::Matrix3d planeInducedHomography(const ProCamPair& pair, const Plane& plane);

// Applies a homography to a pixel.
inline Eigen::Vector2d applyHomography(const Eigen::Matrix3d& H, const Eigen::Vector2d& p) {
    const Eigen::Vector3d q = H * Eigen::Vector3d(p.x(), p.y(), 1.0);
    return q.head<2>() / q.z();
}

// Normalised DLT (Hartley): dst ~ H src for n >= 4 correspondences in general
// position, least squares by SVD for n > 4. H is scaled so H(2,2) = 1 when
// that entry is not near zero, else to unit Frobenius norm.
Eigen::Matrix3d homographyDLT(std::span<const Eigen::Vector2d> src, std::span<const Eigen::Vector2d> dst);

// Scales a homography so that H(2,2) = 1 (or unit norm when H(2,2) ~ 0).
Eigen::Matrix3d normaliseHomography(const Eigen::Matrix3d& H);

}  // namespace keystone::vision
