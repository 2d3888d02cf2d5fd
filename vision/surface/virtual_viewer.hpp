// The triangulated on-board mode: no camera where the audience is, but the
// board's own calibrated camera-projector pair (calibration.yml). Each
// checkerboard corner is seen by the board's camera at c and drawn by the
// projector at p, so it is the surface point where the two rays meet
// (triangulated as the midpoint of their closest approach). A virtual
// viewer camera is then placed on the surface's axis - the normal of the
// plane fitted through the corners, through their centroid, at a
// configured distance, looking back at it - and the corners are projected
// into it: those are the "seen" corners the viewer-camera pipeline
// (fitSurface) takes, so the correction is right for someone standing
// there.
#pragma once

#include <Eigen/Core>
#include <opencv2/core/types.hpp>
#include <string>
#include <vector>

#include "vision/camera.hpp"

namespace keystone::vision::surface {

struct Triangulation {
    std::vector<Eigen::Vector3d> points;  // board camera frame, metres, one per corner
    double rmsGapM = 0;    // RMS distance between the two rays at the corners
    std::string error;     // empty: ok
};

// `cameraCorners`: distorted board camera px; `projectorCorners`: projector
// px, the same order. A corner whose rays are near parallel or meet behind
// either device is an error (a bad calibration or a mislabelled corner).
Triangulation triangulateCorners(const ProCamPair& pair, const std::vector<cv::Point2d>& cameraCorners,
                                 const std::vector<cv::Point2d>& projectorCorners);

// A pinhole camera (no distortion) at `centre`, looking along the rotation's
// third row: X_viewer = R (X_camera - centre).
struct VirtualViewer {
    CameraModel camera;
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    Eigen::Vector2d project(const Eigen::Vector3d& X_c) const { return camera.projectUndistorted(R * (X_c - centre)); }
};

// The viewer `distanceM` from the corners' centroid along the normal of
// their best plane (on the board camera's side), upright as the board
// camera is (its x axis projected onto the view), its image `size` with a
// focal length that shows the corners over `fill` of the width or height.
VirtualViewer viewerOnAxis(const std::vector<Eigen::Vector3d>& points, double distanceM, cv::Size size,
                           double fill = 0.8);

// The corners as the viewer sees them (its px), for fitSurface.
std::vector<cv::Point2d> viewedCorners(const VirtualViewer& viewer, const std::vector<Eigen::Vector3d>& points);

}  // namespace keystone::vision::surface
