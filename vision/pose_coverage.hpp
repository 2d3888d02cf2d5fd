// What the two live projector-camera sessions (the crosses on a card,
// vision/procam_session.hpp; the Gray code over a printed board,
// vision/graycode_session.hpp) share about the poses a person holds:
// whether the target has stayed still over the last frames, whether a pose
// is new, and what the poses taken still lack ("turn the card: left edge
// nearer", "closer", "towards the picture's top left"). Pure.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "vision/procam_calibration.hpp"

namespace keystone::vision {

// The largest distance between corresponding points, camera px.
double largestMotion(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b);

// The target's points over the last `frames` frames.
class StillWatch {
public:
    enum class Verdict { Filling, Moving, Still };
    StillWatch(int frames, double stillPx) : frames_(frames), stillPx_(stillPx) {}
    // This frame's points: Filling until `frames` frames are in, then
    // Still when none of them is farther than stillPx from this frame's.
    Verdict push(std::vector<Eigen::Vector2d> points);
    // The target was lost (or a capture began): start over.
    void clear() { last_.clear(); }

private:
    int frames_;
    double stillPx_;
    std::vector<std::vector<Eigen::Vector2d>> last_;
};

struct CoverageOptions {
    std::string target = "card";  // what the advice calls it
    double tiltDeg = 10;          // "turned" means this far from facing the camera
    double depthRatio = 1.35;     // farthest over nearest pose wanted
    int quarterPoints = 8;        // points wanted in each quarter of the projector's picture
    // A pose is the same as one taken when its plane is within
    // sameDeg of that one's, its distance within sameDepth (a fraction)
    // and its centre within sameMoveM.
    double sameDeg = 8;
    double sameDepth = 0.1;
    double sameMoveM = 0.18;
};

class PoseCoverage {
public:
    explicit PoseCoverage(CoverageOptions options) : options_(std::move(options)) {}
    // Unlike every pose taken or seen.
    bool novel(const CardPose& pose) const;
    // A pose captured whose points are still to be found (the Gray code's
    // decoding): not new any more, not yet coverage.
    void seen(const CardPose& pose) { seen_.push_back(pose); }
    // A pose taken, with how many of its points fell in each quarter of
    // the projector's picture (top left, top right, bottom left, bottom
    // right).
    void add(const CardPose& pose, const std::array<int, 4>& quarters);
    // What the poses taken still lack, as advice.
    std::vector<std::string> missing() const;
    int poses() const { return static_cast<int>(taken_.size()); }

private:
    CoverageOptions options_;
    std::vector<CardPose> taken_, seen_;
    std::array<int, 4> quarters_{0, 0, 0, 0};
};

}  // namespace keystone::vision
