#include "vision/graycode_session.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "vision/camera_calibration.hpp"

namespace keystone::vision {

namespace {

cv::Mat greyOf(const cv::Mat& frame) {
    cv::Mat g;
    if (frame.channels() == 3)
        cv::cvtColor(frame, g, cv::COLOR_BGR2GRAY);
    else
        g = frame.clone();
    return g;
}

CoverageOptions coverageFor(const GrayCodeSessionOptions& o) {
    CoverageOptions c;
    c.target = "board";
    c.tiltDeg = o.tiltDeg;
    c.depthRatio = o.depthRatio;
    c.quarterPoints = o.quarterCorners;
    c.sameDeg = o.newPoseDeg;
    c.sameDepth = 1e9;  // a pose is new by its turn or by how far it moved, nearer or not
    c.sameMoveM = o.newPoseM;
    return c;
}

}  // namespace

GrayCodeSession::GrayCodeSession(CameraModel camera, BoardSpec board, GrayCodeOptions code,
                                 GrayCodeSessionOptions options)
    : camera_(std::move(camera)), board_(board), code_(code), options_(options), patterns_(grayCodePatterns(code)),
      still_(std::max(2, options.stillFrames), options.stillPx), coverage_(coverageFor(options)) {
    options_.settleFrames = std::max(0, options_.settleFrames);
    options_.maxPoses = std::max(3, options_.maxPoses);
    options_.minPoses = std::clamp(options_.minPoses, 3, options_.maxPoses);
    guidance_ = "hold the printed board in the light, facing the camera";
}

void GrayCodeSession::show(int pattern) {
    shown_ = pattern;
    skip_ = options_.settleFrames;
}

ProCamStep GrayCodeSession::advise(const std::string& message) {
    if (message == guidance_) return {};
    guidance_ = message;
    return {ProCamEvent::Guidance, message};
}

std::optional<std::vector<Eigen::Vector2d>> GrayCodeSession::findBoard(const cv::Mat& frame) const {
    const auto found = findBoardCorners(frame, board_.inner);
    if (!found) return std::nullopt;
    std::vector<Eigen::Vector2d> c;
    for (const cv::Point2f& p : found->corners) c.emplace_back(p.x, p.y);
    return c;
}

CardPose GrayCodeSession::poseOf(const std::vector<Eigen::Vector2d>& corners) const {
    std::vector<cv::Point2f> c;
    for (const auto& p : corners) c.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    cv::Mat K(3, 3, CV_64F);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) K.at<double>(i, j) = camera_.K(i, j);
    const auto& d = camera_.distortion;
    const cv::Mat D = (cv::Mat_<double>(1, 5) << d.k1, d.k2, d.p1, d.p2, d.k3);
    cv::Mat rvec, tvec, Rm;
    cv::solvePnP(boardObjectPoints(board_.inner, board_.squareMetres), c, K, D, rvec, tvec);
    cv::Rodrigues(rvec, Rm);
    CardPose pose;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) pose.R(i, j) = Rm.at<double>(i, j);
    // The board's centre, as a card's pose has it.
    const Eigen::Vector3d centre(0.5 * (board_.inner.width - 1) * board_.squareMetres,
                                 0.5 * (board_.inner.height - 1) * board_.squareMetres, 0);
    pose.t = pose.R * centre + Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
    pose.plane.n = pose.R.col(2);
    pose.plane.d = pose.plane.n.dot(pose.t);
    if (pose.plane.d < 0) {
        pose.plane.n = -pose.plane.n;
        pose.plane.d = -pose.plane.d;
    }
    return pose;
}

std::string GrayCodeSession::nextPose() const {
    const auto want = missing();
    if (!want.empty()) return "move the board to a new pose (" + want.front() + ")";
    return "move the board to a new pose (" + std::to_string(std::max(1, options_.minPoses - poses())) + " more)";
}

ProCamStep GrayCodeSession::onFrame(const cv::Mat& frame) {
    if (complete_) return {};
    if (skip_ > 0) {
        --skip_;
        return {};
    }
    switch (phase_) {
    case Phase::Looking: {
        const auto corners = findBoard(frame);
        if (!corners) {
            still_.clear();
            return advise("hold the printed board in the light, facing the camera");
        }
        const StillWatch::Verdict still = still_.push(*corners);
        if (still == StillWatch::Verdict::Filling) return {};
        if (still == StillWatch::Verdict::Moving) return advise("board seen: hold it still");
        if (!coverage_.novel(poseOf(*corners))) return advise("pose taken: " + nextPose());
        start_ = *corners;
        capture_.clear();
        capture_.push_back(greyOf(frame));  // the sequence's white frame
        phase_ = Phase::Capturing;
        show(1);
        guidance_ = "capturing: keep the board still";
        return {ProCamEvent::Capturing, guidance_};
    }
    case Phase::Capturing:
        capture_.push_back(greyOf(frame));
        if (shown_ + 1 < static_cast<int>(patterns_.size())) {
            show(shown_ + 1);
            return {};
        }
        phase_ = Phase::Verifying;
        show(0);
        return {};
    case Phase::Verifying:
        return verify(frame);
    }
    return {};
}

ProCamStep GrayCodeSession::verify(const cv::Mat& frame) {
    phase_ = Phase::Looking;
    still_.clear();
    const auto corners = findBoard(frame);
    if (!corners || largestMotion(*corners, start_) > options_.movedPx) {
        capture_.clear();
        guidance_ = "the board moved while the patterns played: hold it still";
        return {ProCamEvent::PoseDropped, guidance_};
    }
    coverage_.seen(poseOf(start_));
    taken_frames_ = std::move(capture_);
    capture_.clear();
    guidance_ = "pose captured: " + nextPose();
    return {ProCamEvent::Captured, guidance_};
}

ProCamStep GrayCodeSession::addView(const std::optional<GrayCodeView>& view) {
    if (complete_) return {};
    int decoded = 0;
    std::array<int, 4> quarters{0, 0, 0, 0};
    if (view)
        for (const auto& p : view->projector) {
            if (!p) continue;
            ++decoded;
            ++quarters[static_cast<size_t>((2 * p->x() >= code_.width ? 1 : 0) + (2 * p->y() >= code_.height ? 2 : 0))];
        }
    if (decoded < options_.minCorners) {
        guidance_ = "only " + std::to_string(decoded) +
                    " corners of the board in the light: hold it nearer the middle of the picture";
        return {ProCamEvent::PoseDropped, guidance_};
    }
    views_.push_back(*view);
    coverage_.add(poseOf(view->camera), quarters);
    const auto want = missing();
    complete_ = poses() >= options_.maxPoses || (poses() >= options_.minPoses && want.empty());
    std::string message = "pose " + std::to_string(poses()) + " taken (" + std::to_string(decoded) + " corners)";
    if (complete_) {
        guidance_ = message + "; enough poses, solving";
        return {ProCamEvent::Complete, guidance_};
    }
    guidance_ = message + "; next: " + nextPose();
    return {ProCamEvent::PoseTaken, guidance_};
}

}  // namespace keystone::vision
