#include "vision/procam_session.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace keystone::vision {

namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

double cornerMotion(const Quad2& a, const Quad2& b) {
    double m = 0;
    for (size_t i = 0; i < 4; ++i) m = std::max(m, (a[i] - b[i]).norm());
    return m;
}

// The card's turn as the camera sees it, degrees: positive yaw brings its
// right edge nearer, positive pitch its bottom edge (the plane's normal
// points away from the camera).
double yawOf(const CardPose& p) { return std::atan2(p.plane.n.x(), p.plane.n.z()) * kRadToDeg; }
double pitchOf(const CardPose& p) { return std::atan2(p.plane.n.y(), p.plane.n.z()) * kRadToDeg; }

}  // namespace

ProCamSession::ProCamSession(CameraModel camera, CrossGrid grid, Eigen::Vector2d cardSize,
                             ProCamSessionOptions options)
    : camera_(std::move(camera)), grid_(grid), cardSize_(cardSize), options_(options),
      patterns_(calibrationPatterns(grid_)) {
    options_.settleFrames = std::max(0, options_.settleFrames);
    options_.stillFrames = std::max(2, options_.stillFrames);
    options_.maxPoses = std::max(2, options_.maxPoses);
    options_.minPoses = std::clamp(options_.minPoses, 2, options_.maxPoses);
    guidance_ = "hold the card in the light, facing the camera";
}

void ProCamSession::show(int pattern) {
    shown_ = pattern;
    skip_ = options_.settleFrames;
}

ProCamStep ProCamSession::advise(const std::string& message) {
    if (message == guidance_) return {};
    guidance_ = message;
    return {ProCamEvent::Guidance, message};
}

bool ProCamSession::novel(const CardPose& pose) const {
    for (const auto& t : taken_) {
        const double angle = std::acos(std::clamp(pose.plane.n.dot(t.plane.n), -1.0, 1.0)) * kRadToDeg;
        const double depth = std::abs(pose.plane.d - t.plane.d) / t.plane.d;
        const double moved = (pose.t - t.t).norm();
        if (angle < 8 && depth < 0.1 && moved < 0.4 * cardSize_.x()) return false;
    }
    return true;
}

std::vector<std::string> ProCamSession::missing() const {
    std::vector<std::string> out;
    bool left = false, right = false, top = false, bottom = false;
    double dMin = 1e9, dMax = 0;
    for (const auto& p : taken_) {
        left |= yawOf(p) < -options_.tiltDeg;
        right |= yawOf(p) > options_.tiltDeg;
        top |= pitchOf(p) < -options_.tiltDeg;
        bottom |= pitchOf(p) > options_.tiltDeg;
        dMin = std::min(dMin, p.plane.d);
        dMax = std::max(dMax, p.plane.d);
    }
    if (!left) out.push_back("turn the card: left edge nearer");
    if (!right) out.push_back("turn the card: right edge nearer");
    if (!top) out.push_back("tilt the card: top edge nearer");
    if (!bottom) out.push_back("tilt the card: bottom edge nearer");
    if (taken_.empty() || dMax < options_.depthRatio * dMin) {
        char line[96];
        if (taken_.empty())
            std::snprintf(line, sizeof line, "poses near and far");
        else
            std::snprintf(line, sizeof line, "%s (so far %.2f .. %.2f m)", dMin > 1.0 ? "closer" : "farther", dMin,
                          dMax);
        out.emplace_back(line);
    }
    int quarter[4] = {0, 0, 0, 0};
    for (const auto& v : views_)
        for (const auto& c : v.crosses) {
            const int col = c.index % grid_.cols, row = c.index / grid_.cols;
            ++quarter[(2 * col >= grid_.cols ? 1 : 0) + (2 * row >= grid_.rows ? 2 : 0)];
        }
    const char* names[4] = {"top left", "top right", "bottom left", "bottom right"};
    for (int q = 0; q < 4; ++q)
        if (quarter[q] < options_.quarterCrosses) out.push_back(std::string("towards the picture's ") + names[q]);
    return out;
}

ProCamStep ProCamSession::onFrame(const cv::Mat& frame) {
    if (complete_) return {};
    if (skip_ > 0) {
        --skip_;
        return {};
    }
    switch (phase_) {
        case Phase::Looking: {
            const auto corners = detectCardCorners(frame, camera_);
            if (!corners) {
                still_.clear();
                return advise("no card seen: hold the white card in the light, in front of a darker background");
            }
            still_.push_back(*corners);
            if (still_.size() > static_cast<size_t>(options_.stillFrames)) still_.erase(still_.begin());
            if (still_.size() < static_cast<size_t>(options_.stillFrames)) return {};
            for (const auto& q : still_)
                if (cornerMotion(q, still_.back()) > options_.stillPx) return advise("card seen: hold it still");
            const auto pose = estimateCardPose(camera_, *corners, cardSize_);
            if (!pose) return advise("card seen but its pose is unclear: hold it flatter to the camera");
            if (!novel(*pose)) {
                const auto want = missing();
                return advise("pose taken: move the card to a new pose" +
                              (want.empty() ? std::string() : " (" + want.front() + ")"));
            }
            start_ = *corners;
            capture_.assign(1, frame.clone());
            phase_ = Phase::Capturing;
            show(1);
            guidance_ = "capturing: hold the card still";
            return {ProCamEvent::Capturing, guidance_};
        }
        case Phase::Capturing:
            capture_.push_back(frame.clone());
            if (shown_ + 1 < static_cast<int>(patterns_.size())) {
                show(shown_ + 1);
            } else {
                phase_ = Phase::Verifying;
                show(0);
            }
            return {};
        case Phase::Verifying:
            return verify(frame);
    }
    return {};
}

ProCamStep ProCamSession::verify(const cv::Mat& frame) {
    phase_ = Phase::Looking;
    still_.clear();
    const auto corners = detectCardCorners(frame, camera_);
    if (!corners || cornerMotion(*corners, start_) > options_.movedPx) {
        capture_.clear();
        guidance_ = "the card moved while the crosses were shown: hold it still until the pose is taken";
        return {ProCamEvent::PoseDropped, guidance_};
    }
    // The corners of the first and the last white frame, averaged: half the
    // tremor between them.
    Quad2 mean;
    for (size_t i = 0; i < 4; ++i) mean[i] = 0.5 * (start_[i] + (*corners)[i]);
    ProCamView view;
    view.corners = mean;
    view.crosses = detectCrosses(capture_, mean, grid_);
    const auto pose = estimateCardPose(camera_, mean, cardSize_);
    if (static_cast<int>(view.crosses.size()) < options_.minCrosses || !pose) {
        capture_.clear();
        char line[160];
        std::snprintf(line, sizeof line, "only %zu crosses on the card: hold it nearer the middle of the picture",
                      view.crosses.size());
        guidance_ = line;
        return {ProCamEvent::PoseDropped, guidance_};
    }
    views_.push_back(std::move(view));
    taken_.push_back(*pose);
    if (options_.keepFrames) {
        capture_.push_back(frame.clone());  // the closing white frame
        frames_.push_back(std::move(capture_));
    }
    capture_.clear();
    const auto want = missing();
    complete_ = poses() >= options_.maxPoses || (poses() >= options_.minPoses && want.empty());
    char line[128];
    std::snprintf(line, sizeof line, "pose %d taken (%zu crosses)", poses(), views_.back().crosses.size());
    std::string message = line;
    if (complete_) {
        message += "; enough poses, solving";
    } else {
        message += "; next: move the card to a new pose";
        if (!want.empty()) message += " (" + want.front() + ")";
        else message += " (" + std::to_string(options_.minPoses - poses()) + " more)";
    }
    guidance_ = message;
    return {complete_ ? ProCamEvent::Complete : ProCamEvent::PoseTaken, message};
}

}  // namespace keystone::vision
