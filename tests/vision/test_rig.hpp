// Shared synthetic fixtures for the vision tests: a projector-camera pair
// like the board's (independent of sim/, so these tests need nothing else).
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "vision/camera.hpp"

namespace keystone::vision::testing {

inline Eigen::Matrix3d rotation(double rx, double ry, double rz) {
    return (Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()) *
            Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()))
        .toRotationMatrix();
}

// Camera 640x480 with barrel distortion; projector 854x480 6 cm to the
// right, toed in by 2 degrees, principal point low (projectors throw up).
inline ProCamPair makePair() {
    ProCamPair p;
    p.camera.width = 640;
    p.camera.height = 480;
    p.camera.K << 610.0, 0.0, 322.5, 0.0, 605.0, 238.0, 0.0, 0.0, 1.0;
    p.camera.distortion = {-0.12, 0.05, 0.001, -0.0005, -0.01};
    p.projector.width = 854;
    p.projector.height = 480;
    p.projector.K << 1050.0, 0.0, 427.0, 0.0, 1050.0, 470.0, 0.0, 0.0, 1.0;
    p.R = rotation(0.01, -0.035, 0.004);
    const Eigen::Vector3d centre(0.06, 0.004, -0.002);  // projector centre, camera frame
    p.t = -p.R * centre;
    return p;
}

// A plane n . X = d from a tilt (radians about y then x) and distance.
inline Plane tiltedPlane(double yaw, double pitch, double d) {
    Plane pl;
    pl.n = (rotation(pitch, yaw, 0) * Eigen::Vector3d::UnitZ()).normalized();
    pl.d = d;
    return pl;
}

inline double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return std::atan2(a.cross(b).norm(), a.dot(b));
}

}  // namespace keystone::vision::testing
