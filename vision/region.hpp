// Recovery of the 3D projection region from its corners in the camera
// (seed 000, Part 3): each corner is the meeting point of a camera ray and a
// projector ray; the four are tied together by the co-planarity constraint.
#pragma once

#include <Eigen/Core>
#include <array>
#include <span>

#include "vision/camera.hpp"

namespace keystone::vision {

using Quad2 = std::array<Eigen::Vector2d, 4>;  // corners, order TL TR BR BL
using Quad3 = std::array<Eigen::Vector3d, 4>;

struct Region3D {
    Quad3 corners;  // camera frame, metres
    Plane plane;    // least-squares plane through the corners, d > 0
};

// Step 1 of recoverRegion alone: each corner by SVD of its 4x4 system below.
Quad3 triangulateCorners(const ProCamPair& pair, const Quad2& camCorners, const Quad2& projCorners);

// camCorners: undistorted camera pixels of the projector pixels projCorners.
// Step 1, per corner: the 4x4 homogeneous system
//   [ x_c * k3^T - k1^T ]          K = [k1; k2; k3] (3x4, K [I|0])
//   [ y_c * k3^T - k2^T ] X = 0    G = [g1; g2; g3]
//   [ u_p * g3^T - g1^T ]
//   [ v_p * g3^T - g2^T ]
// solved by SVD (rows scaled to unit norm). Step 2: joint Levenberg-Marquardt
// refinement of the four corners (12 unknowns), started from step 1,
// minimising geometric residuals in pixels: each corner's reprojection error
// in the camera (undistorted pixels) and in the projector (weighted 10x: the
// projector corners are exact, the camera's are measured), plus
// coplanarityWeight times the co-planarity residual: det[X1-X0, X2-X0, X3-X0]
// / |(X2-X0) x (X3-X1)|, the distance between the quad's two diagonals in
// metres, scaled to camera pixels by f / (mean corner depth). Noise-free
// input gives the exact corners for any weight. With noise the plane normal
// is dominated by the depth error of triangulating over the short baseline
// (about 4 degrees at 0.5 px, 2 m, 6 cm); the refinement gains a few percent
// over fitting a plane to the step 1 corners, which is about all the one
// redundant degree of freedom allows.
Region3D recoverRegion(const ProCamPair& pair, const Quad2& camCorners, const Quad2& projCorners,
                       double coplanarityWeight = 1.0);

// Least-squares plane through points (SVD of the centred points), oriented so
// that d > 0 (normal pointing away from the camera centre).
Plane fitPlane(std::span<const Eigen::Vector3d> points);

}  // namespace keystone::vision
