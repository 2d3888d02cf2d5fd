// Camera, projector and the projector-camera pair, in the conventions of
// CONVENTIONS.md: pixel centres at integer coordinates, camera frame x right,
// y down, z forward, metres; the projector is an inverse camera with pose
// X_p = R * X_c + t.
#pragma once

#include <Eigen/Core>

namespace keystone::vision {

// OpenCV's five-coefficient lens model (k1 k2 p1 p2 k3).
struct Distortion {
    double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;

    bool isZero() const { return k1 == 0 && k2 == 0 && p1 == 0 && p2 == 0 && k3 == 0; }
};

struct CameraModel {
    int width = 0;
    int height = 0;
    Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
    Distortion distortion;

    // Undistorted pixel -> distorted pixel (what the sensor records).
    Eigen::Vector2d distort(const Eigen::Vector2d& undistorted) const;
    // Distorted pixel -> undistorted pixel; inverts distort() by Newton steps,
    // agreeing with cv::undistortPoints to well below 1e-6 px inside the image.
    Eigen::Vector2d undistort(const Eigen::Vector2d& distorted) const;
    // 3D point in the camera frame -> undistorted pixel (pinhole only).
    Eigen::Vector2d projectUndistorted(const Eigen::Vector3d& X) const;
    // 3D point in the camera frame -> distorted pixel (cv::projectPoints).
    Eigen::Vector2d project(const Eigen::Vector3d& X) const { return distort(projectUndistorted(X)); }
    // Direction (unit, z > 0) of the ray through a distorted pixel.
    Eigen::Vector3d ray(const Eigen::Vector2d& distorted) const;
    // Direction (unit) of the ray through an undistorted pixel.
    Eigen::Vector3d rayUndistorted(const Eigen::Vector2d& undistorted) const;
};

// The projector: intrinsics only, no lens distortion.
struct ProjectorModel {
    int width = 0;
    int height = 0;
    Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
};

// A plane n . X = d in the camera frame: n unit, d > 0 metres.
struct Plane {
    Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
    double d = 1.0;

    // Parameter along a ray from `origin` with direction `dir`; negative or
    // infinite when the ray misses in front.
    double intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const;
};

struct ProCamPair {
    CameraModel camera;
    ProjectorModel projector;
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // camera -> projector rotation
    Eigen::Vector3d t = Eigen::Vector3d::Zero();      // camera -> projector translation, metres

    // The seed's 3x4 projection matrix G = Kp [R | t]: camera-frame 3D point
    // to homogeneous projector pixel.
    Eigen::Matrix<double, 3, 4> G() const;
    // 3D camera-frame point -> projector pixel.
    Eigen::Vector2d projectToProjector(const Eigen::Vector3d& X_c) const;
    // Where projector pixel `xp` lands on the plane, in the camera frame.
    // Returns false when the projector ray misses the plane in front.
    bool castProjectorRay(const Eigen::Vector2d& xp, const Plane& plane, Eigen::Vector3d* X_c) const;
    // The projector's optical centre in the camera frame: -R^T t.
    Eigen::Vector3d projectorCentre() const { return -R.transpose() * t; }
};

}  // namespace keystone::vision
