#include "vision/graycode_session.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "vision/camera_calibration.hpp"

namespace keystone::vision {

namespace {

double largestMotion(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b) {
    double m = 0;
    for (size_t i = 0; i < a.size() && i < b.size(); ++i) m = std::max(m, (a[i] - b[i]).norm());
    return m;
}

cv::Mat greyOf(const cv::Mat& frame) {
    cv::Mat g;
    if (frame.channels() == 3)
        cv::cvtColor(frame, g, cv::COLOR_BGR2GRAY);
    else
        g = frame.clone();
    return g;
}

}  // namespace

GrayCodeSession::GrayCodeSession(CameraModel camera, BoardSpec board, GrayCodeOptions code,
                                 GrayCodeSessionOptions options)
    : camera_(std::move(camera)), board_(board), code_(code), options_(options), patterns_(grayCodePatterns(code)) {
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

GrayCodeSession::BoardPose GrayCodeSession::poseOf(const std::vector<Eigen::Vector2d>& corners) const {
    std::vector<cv::Point2f> c;
    for (const auto& p : corners) c.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    cv::Mat K(3, 3, CV_64F);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) K.at<double>(i, j) = camera_.K(i, j);
    const auto& d = camera_.distortion;
    const cv::Mat D = (cv::Mat_<double>(1, 5) << d.k1, d.k2, d.p1, d.p2, d.k3);
    BoardPose pose;
    cv::solvePnP(boardObjectPoints(board_.inner, board_.squareMetres), c, K, D, pose.rvec, pose.tvec);
    return pose;
}

bool GrayCodeSession::novel(const BoardPose& pose) const {
    const auto rotation = [](const cv::Mat& r) {
        const Eigen::Vector3d w(r.at<double>(0), r.at<double>(1), r.at<double>(2));
        const double a = w.norm();
        return a < 1e-12 ? Eigen::Matrix3d::Identity() : Eigen::AngleAxisd(a, w / a).toRotationMatrix();
    };
    const Eigen::Matrix3d R = rotation(pose.rvec);
    const Eigen::Vector3d t(pose.tvec.at<double>(0), pose.tvec.at<double>(1), pose.tvec.at<double>(2));
    for (const BoardPose& p : taken_) {
        const double deg = Eigen::AngleAxisd(R * rotation(p.rvec).transpose()).angle() * 180 / std::numbers::pi;
        const Eigen::Vector3d tp(p.tvec.at<double>(0), p.tvec.at<double>(1), p.tvec.at<double>(2));
        if (deg < options_.newPoseDeg && (t - tp).norm() < options_.newPoseM) return false;
    }
    return true;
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
        still_.push_back(*corners);
        if (static_cast<int>(still_.size()) > options_.stillFrames) still_.erase(still_.begin());
        if (static_cast<int>(still_.size()) < options_.stillFrames) return advise("board seen: hold it still");
        for (const auto& c : still_)
            if (largestMotion(c, still_.back()) > options_.stillPx) return advise("board seen: hold it still");
        if (!novel(poseOf(*corners))) return advise("move the board to a new pose (turn it, nearer or farther)");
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
    taken_.push_back(poseOf(start_));
    taken_frames_ = std::move(capture_);
    capture_.clear();
    const int left = options_.minPoses - poses();
    if (left <= 0) {
        complete_ = true;
        guidance_ = "pose " + std::to_string(poses()) + " taken; enough poses, solving";
        return {ProCamEvent::Complete, guidance_};
    }
    guidance_ = "pose " + std::to_string(poses()) + " taken; next: move the board to a new pose (" +
                std::to_string(left) + " more)";
    return {ProCamEvent::PoseTaken, guidance_};
}

}  // namespace keystone::vision
