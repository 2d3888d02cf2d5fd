// Camera intrinsics from views of a printed checkerboard: the corners of each
// view (the project's detector where it finds the board, else OpenCV's
// findChessboardCorners + cornerSubPix), OpenCV's calibrateCamera over them,
// per-view reprojection errors, and views that do not fit dropped and the
// calibration redone. Pure: images and corners in, a result out; no I/O.
#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "vision/camera.hpp"

namespace keystone::vision {

// Where a view's corners came from.
enum class CornerSource { Project, OpenCV };

struct BoardCorners {
    std::vector<cv::Point2f> corners;  // camera px, row-major, inner.width x inner.height
    CornerSource source = CornerSource::Project;
};

enum class CornerDetectors { ProjectThenOpenCV, OpenCVOnly };

// The inner corners of a cols x rows board in one image (BGR8 or GRAY8), or
// nothing when no detector finds the whole board. OpenCVOnly skips the
// project's detector (for comparisons).
std::optional<BoardCorners> findBoardCorners(const cv::Mat& image, cv::Size inner,
                                             CornerDetectors detectors = CornerDetectors::ProjectThenOpenCV);

// The board's inner corners in its own plane (z = 0), metres, row-major.
std::vector<cv::Point3f> boardObjectPoints(cv::Size inner, double squareMetres);

struct CalibrationView {
    std::string name;                  // for messages and the rejection list
    std::vector<cv::Point2f> corners;  // as boardObjectPoints orders them
};

struct CameraCalibrationOptions {
    // A view is dropped when its reprojection RMS exceeds both this many
    // times the median of the views' RMS and `rejectMinPx`: the factor
    // judges a view against the others (a soft lens's views are all near
    // 1 px), the floor keeps a sharp camera's 0.25 px view when the median
    // is 0.05 px.
    double rejectFactor = 3.0;
    double rejectMinPx = 0.3;
    // Fewest views calibrateCamera is run on.
    int minViews = 3;
    int flags = 0;  // calibrateCamera flags (0: k1 k2 p1 p2 k3, fx, fy, cx, cy)
};

struct ViewError {
    std::string name;
    double rmsPx = 0;   // reprojection RMS of the view under the calibration it was last part of
    bool used = false;  // part of the final calibration
};

struct CameraCalibrationResult {
    CameraModel camera;
    double rmsPx = 0;                   // over all corners of the views used
    std::vector<ViewError> views;       // in input order
    std::vector<std::string> rejected;  // views dropped as not fitting, in the order dropped
    std::vector<std::string> messages;  // one line per dropped view, with its figures
};

// Calibrates from the views, dropping the worst-fitting view and calibrating
// again while one does not fit (see CameraCalibrationOptions). Throws
// std::invalid_argument on a bad board size or square, std::runtime_error
// when fewer than options.minViews views are usable.
CameraCalibrationResult calibrateCameraFromViews(const std::vector<CalibrationView>& views, cv::Size imageSize,
                                                 cv::Size inner, double squareMetres,
                                                 const CameraCalibrationOptions& options = {});

}  // namespace keystone::vision
