// The live Gray code calibration (vision/graycode.hpp) as a state machine
// fed one camera frame at a time, as vision/procam_session.hpp is for the
// crosses. It says what the projector shows now; the caller shows it and
// hands over the frames that follow.
//
//   looking    the projector shows white; the printed board is found in
//              every frame and, once it has stayed put for a few frames at
//              a pose unlike those taken, the capture starts (that frame
//              is the sequence's white frame);
//   capturing  the rest of the sequence, each pattern after `settleFrames`
//              frames for the camera to catch up;
//   verifying  white again: the board must not have moved since the first
//              frame, or the pose is dropped.
//
// A pose taken leaves its frames (grayCodePatterns' order, 8-bit grey) for
// the caller to decode where it likes (grayCodeView, on a worker: longer
// than a frame), so that the session keeps one pose's frames at most.
// Pure: no I/O.
#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "vision/graycode_solve.hpp"
#include "vision/procam_session.hpp"

namespace keystone::vision {

struct GrayCodeSessionOptions {
    int settleFrames = 2;     // frames between a pattern change and the first frame that shows it
    int stillFrames = 3;      // frames the board must stay within stillPx before a capture
    double stillPx = 0.6;     // largest corner motion over those frames, camera px
    double movedPx = 0.8;     // largest corner motion over a capture
    int minPoses = 8;         // the session finishes here
    double newPoseDeg = 8;    // a pose is new when turned this far from every pose taken ...
    double newPoseM = 0.1;    // ... or moved this far
};

class GrayCodeSession {
public:
    GrayCodeSession(CameraModel camera, BoardSpec board, GrayCodeOptions code, GrayCodeSessionOptions options);

    // What the projector should show now (BGR8, projector size).
    const cv::Mat& pattern() const { return patterns_[static_cast<size_t>(shown_)]; }
    // One camera frame (BGR8 or grey, camera size), taken after pattern()
    // was shown. Events as ProCamSession's.
    ProCamStep onFrame(const cv::Mat& frame);
    // The frames of the pose last taken (after PoseTaken or Complete),
    // moved out; empty when taken already or none.
    std::vector<cv::Mat> takeFrames() { return std::move(taken_frames_); }

    int poses() const { return static_cast<int>(taken_.size()); }
    bool complete() const { return complete_; }
    const std::string& guidance() const { return guidance_; }

private:
    enum class Phase { Looking, Capturing, Verifying };
    struct BoardPose {
        cv::Mat rvec, tvec;
    };
    ProCamStep advise(const std::string& message);
    void show(int pattern);
    std::optional<std::vector<Eigen::Vector2d>> findBoard(const cv::Mat& frame) const;
    BoardPose poseOf(const std::vector<Eigen::Vector2d>& corners) const;
    bool novel(const BoardPose& pose) const;
    ProCamStep verify(const cv::Mat& frame);

    CameraModel camera_;
    BoardSpec board_;
    GrayCodeOptions code_;
    GrayCodeSessionOptions options_;
    std::vector<cv::Mat> patterns_;
    int shown_ = 0;
    int skip_ = 0;
    Phase phase_ = Phase::Looking;
    std::vector<std::vector<Eigen::Vector2d>> still_;
    std::vector<Eigen::Vector2d> start_;
    std::vector<cv::Mat> capture_;
    std::vector<cv::Mat> taken_frames_;
    std::vector<BoardPose> taken_;
    std::string guidance_;
    bool complete_ = false;
};

}  // namespace keystone::vision
