// The live camera calibration (`keystonectl calibrate camera`) as a state
// machine fed one camera frame at a time: a person shows a printed
// checkerboard; a view is taken when the whole board is found, has stayed
// still for a few frames and is in a pose unlike those taken. It says what
// the coverage still lacks, and is complete when the views have
//
//   - the board turned each way (left, right, top and bottom edge nearer),
//   - a near view (the inner corners' outline over a fifth of the image)
//     and a far one,
//   - corners of the board in each of the view's 3 x 3 cells, the view's
//     corners above all, where the lens distortion is strongest,
//
// or when it has maxViews. The board's turn is measured with a pose from
// the camera model given (the one in use, or a guess on a new board: a
// focal length off by a fifth changes the angles a little, not their
// signs). Pure: frames in, events and views out; the caller solves them
// with calibrateCameraFromViews.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "vision/camera.hpp"
#include "vision/camera_calibration.hpp"

namespace keystone::vision {

struct CameraSessionOptions {
    int stillFrames = 3;      // frames the board must stay within stillPx before a view is taken
    double stillPx = 0.8;     // largest corner motion over those frames, camera px
    int minViews = 10;        // views before the coverage may finish the session
    int maxViews = 20;        // the session finishes here whatever the coverage
    double tiltDeg = 18;      // "turned" means this far from facing the camera
    double nearArea = 0.2;    // a near view: the inner corners' outline over this fraction of the image
    double farArea = 0.08;    // a far view: under this fraction
    int cellCorners = 4;      // board corners wanted in each of the view's 3 x 3 cells
    bool keepFrames = false;  // keep each view's frame (to record the session)
};

enum class CameraSessionEvent {
    None,      // nothing new
    Guidance,  // the advice changed (message)
    ViewTaken, // a view was kept
    Complete,  // enough views: solve
};

struct CameraSessionStep {
    CameraSessionEvent event = CameraSessionEvent::None;
    std::string message;
};

class CameraSession {
public:
    // `guess`: the camera model the board's turn is measured with; its size
    // is the frames' size.
    CameraSession(CameraModel guess, cv::Size inner, double squareMetres, CameraSessionOptions options);

    // One camera frame (BGR8, the guess's size).
    CameraSessionStep onFrame(const cv::Mat& frame);

    const std::vector<CalibrationView>& views() const { return views_; }
    // Each view's frame, in order (keepFrames).
    const std::vector<cv::Mat>& frames() const { return frames_; }
    int viewCount() const { return static_cast<int>(views_.size()); }
    bool complete() const { return complete_; }
    // What the coverage still lacks, as advice ("tilt left", "closer", ...).
    std::vector<std::string> missing() const;
    const std::string& guidance() const { return guidance_; }
    cv::Size imageSize() const { return {guess_.width, guess_.height}; }
    cv::Size inner() const { return inner_; }
    double squareMetres() const { return square_; }

private:
    // What a view adds to the coverage.
    struct Shape {
        double yawDeg = 0, pitchDeg = 0;  // positive: right / bottom edge nearer
        double area = 0;                  // the board's outline over the image's area
        cv::Point2d centre;               // of the corners, px
        int cells[9] = {};                // corners per 3 x 3 cell of the view
    };
    CameraSessionStep advise(const std::string& message);
    bool shapeOf(const std::vector<cv::Point2f>& corners, Shape* out) const;
    bool novel(const Shape& s) const;

    CameraModel guess_;
    cv::Size inner_;
    double square_;
    CameraSessionOptions options_;
    std::vector<cv::Point3f> object_;
    std::vector<std::vector<cv::Point2f>> still_;  // the board's corners over the last frames
    std::vector<CalibrationView> views_;
    std::vector<Shape> shapes_;
    std::vector<cv::Mat> frames_;
    std::string guidance_;
    bool complete_ = false;
};

}  // namespace keystone::vision
