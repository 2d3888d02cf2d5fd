#include "vision/procam_session.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace keystone::vision {

namespace {

double cornerMotion(const Quad2& a, const Quad2& b) {
    double m = 0;
    for (size_t i = 0; i < 4; ++i) m = std::max(m, (a[i] - b[i]).norm());
    return m;
}

CoverageOptions coverageFor(const ProCamSessionOptions& o, const Eigen::Vector2d& cardSize) {
    CoverageOptions c;
    c.target = "card";
    c.tiltDeg = o.tiltDeg;
    c.depthRatio = o.depthRatio;
    c.quarterPoints = o.quarterCrosses;
    c.sameMoveM = 0.4 * cardSize.x();
    return c;
}

}  // namespace

ProCamSession::ProCamSession(CameraModel camera, CrossGrid grid, Eigen::Vector2d cardSize,
                             ProCamSessionOptions options)
    : camera_(std::move(camera)), grid_(grid), cardSize_(cardSize), options_(options),
      patterns_(calibrationPatterns(grid_)), still_(std::max(2, options.stillFrames), options.stillPx),
      coverage_(coverageFor(options, cardSize)) {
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

std::vector<std::string> ProCamSession::missing() const { return coverage_.missing(); }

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
            const StillWatch::Verdict still = still_.push({corners->begin(), corners->end()});
            if (still == StillWatch::Verdict::Filling) return {};
            if (still == StillWatch::Verdict::Moving) return advise("card seen: hold it still");
            const auto pose = estimateCardPose(camera_, *corners, cardSize_);
            if (!pose) return advise("card seen but its pose is unclear: hold it flatter to the camera");
            if (!coverage_.novel(*pose)) {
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
    std::array<int, 4> quarters{0, 0, 0, 0};
    for (const auto& c : view.crosses) {
        const int col = c.index % grid_.cols, row = c.index / grid_.cols;
        ++quarters[static_cast<size_t>((2 * col >= grid_.cols ? 1 : 0) + (2 * row >= grid_.rows ? 2 : 0))];
    }
    views_.push_back(std::move(view));
    coverage_.add(*pose, quarters);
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
