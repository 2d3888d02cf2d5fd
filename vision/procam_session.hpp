// The live projector-camera calibration (seed 000's card and crosses) as a
// state machine fed one camera frame at a time. It says what the projector
// shows now; the caller shows it and hands over the frames that follow.
//
//   looking    the projector shows white; the card is found in every frame
//              and, once it has stayed put for a few frames at a pose
//              unlike those taken, the capture starts;
//   capturing  the cross frames (all crosses, then one per bit of the cross
//              index), each after `settleFrames` frames for the camera to
//              catch up;
//   verifying  white again: the card must not have moved since the first
//              white frame, or the pose is dropped; its crosses are found
//              and the pose kept when enough are on the card.
//
// The coverage it wants, and says is missing: the card turned each way,
// a spread of distances, crosses in every quarter of the picture. Pure: no
// I/O, frames in, patterns and events out.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "vision/pose_coverage.hpp"
#include "vision/procam_solve.hpp"

namespace keystone::vision {

struct ProCamSessionOptions {
    int settleFrames = 2;     // frames between a pattern change and the first frame that shows it
    int stillFrames = 3;      // frames the card must stay within stillPx before a capture
    double stillPx = 0.6;     // largest corner motion over those frames, camera px
    double movedPx = 0.8;     // largest corner motion over a capture
    int minCrosses = 12;      // crosses on the card for a pose to count
    int minPoses = 6;         // poses before the coverage may finish the session
    int maxPoses = 12;        // the session finishes here whatever the coverage
    double tiltDeg = 10;      // "turned" means this far from facing the camera
    double depthRatio = 1.35; // farthest over nearest pose wanted
    int quarterCrosses = 8;   // crosses wanted in each quarter of the picture
    bool keepFrames = false;  // keep every pose's frames (to record the session)
};

enum class ProCamEvent {
    None,       // nothing new
    Guidance,   // the advice changed (message)
    Capturing,  // the card is still: the crosses are being shown
    PoseTaken,  // a pose was kept
    PoseDropped,  // a pose was not kept (message says why)
    Complete,   // enough poses: solve
    Captured,   // (Gray code) a pose's sequence is in: its frames are to be decoded
};

struct ProCamStep {
    ProCamEvent event = ProCamEvent::None;
    std::string message;
};

// What the daemon drives, whichever the method: it shows pattern(),
// feeds the camera frames that follow, and reports the rest.
class ProjectorSession {
public:
    virtual ~ProjectorSession() = default;
    // What the projector should show now (BGR8, projector size).
    virtual const cv::Mat& pattern() const = 0;
    // One camera frame (BGR8, camera size), taken after pattern() was shown.
    virtual ProCamStep onFrame(const cv::Mat& frame) = 0;
    virtual int poses() const = 0;
    virtual std::vector<std::string> missing() const = 0;
    virtual const std::string& guidance() const = 0;
    virtual const CameraModel& camera() const = 0;
};

class ProCamSession final : public ProjectorSession {
public:
    ProCamSession(CameraModel camera, CrossGrid grid, Eigen::Vector2d cardSize, ProCamSessionOptions options);

    const cv::Mat& pattern() const override { return patterns_[static_cast<size_t>(shown_)]; }
    ProCamStep onFrame(const cv::Mat& frame) override;

    const std::vector<ProCamView>& views() const { return views_; }
    // Per kept pose, its frames in calibrationPatterns' order and the
    // closing white frame (keepFrames).
    const std::vector<std::vector<cv::Mat>>& frames() const { return frames_; }
    int poses() const override { return static_cast<int>(views_.size()); }
    bool complete() const { return complete_; }
    // What the coverage still lacks, as advice ("left edge nearer", ...).
    std::vector<std::string> missing() const override;
    // The advice now: what to do next.
    const std::string& guidance() const override { return guidance_; }
    const CrossGrid& grid() const { return grid_; }
    const CameraModel& camera() const override { return camera_; }
    const Eigen::Vector2d& cardSize() const { return cardSize_; }

private:
    enum class Phase { Looking, Capturing, Verifying };
    ProCamStep advise(const std::string& message);
    void show(int pattern);
    ProCamStep verify(const cv::Mat& frame);

    CameraModel camera_;
    CrossGrid grid_;
    Eigen::Vector2d cardSize_;
    ProCamSessionOptions options_;
    std::vector<cv::Mat> patterns_;
    int shown_ = 0;  // index into patterns_
    int skip_ = 0;   // frames still to let pass before one shows pattern()
    Phase phase_ = Phase::Looking;
    StillWatch still_;             // the card's corners over the last frames
    Quad2 start_{};                // the first white frame's corners of the pose being captured
    std::vector<cv::Mat> capture_;
    std::vector<ProCamView> views_;
    PoseCoverage coverage_;        // the poses taken
    std::vector<std::vector<cv::Mat>> frames_;
    std::string guidance_;
    bool complete_ = false;
};

}  // namespace keystone::vision
