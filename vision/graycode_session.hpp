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
// A pose captured (Captured) leaves its frames (grayCodePatterns' order,
// 8-bit grey) for the caller to decode where it likes (grayCodeView, on a
// worker: longer than a frame), so that the session keeps one pose's
// frames at most; the caller hands the decoded view back (addView), which
// keeps the pose when enough of its corners were decoded (PoseTaken),
// counts where they fall in the projector's picture for the coverage, and
// says Complete when the poses cover it (vision/pose_coverage.hpp: turned
// each way, near and far, every quarter of the picture) or there are
// maxPoses. Meanwhile the session looks for the next pose. Pure: no I/O.
#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "vision/graycode_solve.hpp"
#include "vision/pose_coverage.hpp"
#include "vision/procam_session.hpp"

namespace keystone::vision {

struct GrayCodeSessionOptions {
    int settleFrames = 2;     // frames between a pattern change and the first frame that shows it
    int stillFrames = 3;      // frames the board must stay within stillPx before a capture
    double stillPx = 0.6;     // largest corner motion over those frames, camera px
    double movedPx = 0.8;     // largest corner motion over a capture
    int minPoses = 8;         // poses before the coverage may finish the session
    int maxPoses = 12;        // the session finishes here whatever the coverage
    int minCorners = 12;      // decoded corners for a pose to count (the solve's GrayCodeSolveOptions::minCorners)
    double newPoseDeg = 8;    // a pose is new when turned this far from every pose taken ...
    double newPoseM = 0.1;    // ... or moved this far
    double tiltDeg = 10;      // as ProCamSessionOptions'
    double depthRatio = 1.35;
    int quarterCorners = 8;   // decoded corners wanted in each quarter of the picture
};

class GrayCodeSession final : public ProjectorSession {
public:
    GrayCodeSession(CameraModel camera, BoardSpec board, GrayCodeOptions code, GrayCodeSessionOptions options);

    const cv::Mat& pattern() const override { return patterns_[static_cast<size_t>(shown_)]; }
    // One camera frame (BGR8 or grey, camera size), taken after pattern()
    // was shown. Events as ProCamSession's, and Captured.
    ProCamStep onFrame(const cv::Mat& frame) override;
    // The frames of the pose last captured (after Captured), moved out;
    // empty when taken already or none.
    std::vector<cv::Mat> takeFrames() { return std::move(taken_frames_); }
    // A captured pose decoded (nullopt: the board was not found in its
    // white frame), in the order captured: PoseTaken, PoseDropped (too few
    // corners decoded) or Complete.
    ProCamStep addView(const std::optional<GrayCodeView>& view);

    // Poses kept (decoded), their views.
    int poses() const override { return static_cast<int>(views_.size()); }
    const std::vector<GrayCodeView>& views() const { return views_; }
    bool complete() const { return complete_; }
    std::vector<std::string> missing() const override { return coverage_.missing(); }
    const std::string& guidance() const override { return guidance_; }
    const CameraModel& camera() const override { return camera_; }
    const BoardSpec& board() const { return board_; }
    const GrayCodeOptions& code() const { return code_; }

private:
    enum class Phase { Looking, Capturing, Verifying };
    ProCamStep advise(const std::string& message);
    void show(int pattern);
    std::optional<std::vector<Eigen::Vector2d>> findBoard(const cv::Mat& frame) const;
    CardPose poseOf(const std::vector<Eigen::Vector2d>& corners) const;
    ProCamStep verify(const cv::Mat& frame);
    std::string nextPose() const;

    CameraModel camera_;
    BoardSpec board_;
    GrayCodeOptions code_;
    GrayCodeSessionOptions options_;
    std::vector<cv::Mat> patterns_;
    int shown_ = 0;
    int skip_ = 0;
    Phase phase_ = Phase::Looking;
    StillWatch still_;
    PoseCoverage coverage_;
    std::vector<Eigen::Vector2d> start_;
    std::vector<cv::Mat> capture_;
    std::vector<cv::Mat> taken_frames_;
    std::vector<GrayCodeView> views_;
    std::string guidance_;
    bool complete_ = false;
};

}  // namespace keystone::vision
