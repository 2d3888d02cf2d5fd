// The tracked state: the screen plane written as z = w - p x - q y in the
// camera frame, i.e. (p, q, 1) . X = w. (p, q) are the plane's slopes, the
// two degrees of freedom of its normal; w is its depth on the optical axis.
// This form needs no square root or trigonometry anywhere in the filter:
// the plane's "inverse-depth normal" m = (p, q, 1) / w makes both the
// ray-plane intersection and the plane-induced homography rational in the
// state, which suits fixed-point arithmetic.
#pragma once

#include <cmath>

#include "vision/camera.hpp"

namespace keystone::vision {

struct PlaneState {
    double p = 0;
    double q = 0;
    double w = 1;

    Plane toPlane() const {
        const double norm = std::sqrt(p * p + q * q + 1);
        Plane plane;
        plane.n = Eigen::Vector3d(p, q, 1) / norm;
        plane.d = w / norm;
        return plane;
    }

    // Requires plane.n.z() > 0 (a wall the camera faces), which holds for
    // every plane the camera can see the projection on.
    static PlaneState fromPlane(const Plane& plane) {
        const double nz = plane.n.z();
        return {plane.n.x() / nz, plane.n.y() / nz, plane.d / nz};
    }
};

}  // namespace keystone::vision
