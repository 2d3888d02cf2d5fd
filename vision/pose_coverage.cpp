#include "vision/pose_coverage.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace keystone::vision {

namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

// The target's turn as the camera sees it, degrees: positive yaw brings its
// right edge nearer, positive pitch its bottom edge (the plane's normal
// points away from the camera).
double yawOf(const CardPose& p) { return std::atan2(p.plane.n.x(), p.plane.n.z()) * kRadToDeg; }
double pitchOf(const CardPose& p) { return std::atan2(p.plane.n.y(), p.plane.n.z()) * kRadToDeg; }

}  // namespace

double largestMotion(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b) {
    double m = 0;
    for (size_t i = 0; i < a.size() && i < b.size(); ++i) m = std::max(m, (a[i] - b[i]).norm());
    return m;
}

StillWatch::Verdict StillWatch::push(std::vector<Eigen::Vector2d> points) {
    last_.push_back(std::move(points));
    if (last_.size() > static_cast<size_t>(frames_)) last_.erase(last_.begin());
    if (last_.size() < static_cast<size_t>(frames_)) return Verdict::Filling;
    for (const auto& p : last_)
        if (largestMotion(p, last_.back()) > stillPx_) return Verdict::Moving;
    return Verdict::Still;
}

bool PoseCoverage::novel(const CardPose& pose) const {
    std::vector<const CardPose*> known;
    for (const auto& t : taken_) known.push_back(&t);
    for (const auto& t : seen_) known.push_back(&t);
    for (const CardPose* k : known) {
        const CardPose& t = *k;
        const double angle = std::acos(std::clamp(pose.plane.n.dot(t.plane.n), -1.0, 1.0)) * kRadToDeg;
        const double depth = std::abs(pose.plane.d - t.plane.d) / t.plane.d;
        const double moved = (pose.t - t.t).norm();
        if (angle < options_.sameDeg && depth < options_.sameDepth && moved < options_.sameMoveM) return false;
    }
    return true;
}

void PoseCoverage::add(const CardPose& pose, const std::array<int, 4>& quarters) {
    taken_.push_back(pose);
    for (size_t q = 0; q < 4; ++q) quarters_[q] += quarters[q];
}

std::vector<std::string> PoseCoverage::missing() const {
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
    const std::string& t = options_.target;
    if (!left) out.push_back("turn the " + t + ": left edge nearer");
    if (!right) out.push_back("turn the " + t + ": right edge nearer");
    if (!top) out.push_back("tilt the " + t + ": top edge nearer");
    if (!bottom) out.push_back("tilt the " + t + ": bottom edge nearer");
    if (taken_.empty() || dMax < options_.depthRatio * dMin) {
        char line[96];
        if (taken_.empty())
            std::snprintf(line, sizeof line, "poses near and far");
        else
            std::snprintf(line, sizeof line, "%s (so far %.2f .. %.2f m)", dMin > 1.0 ? "closer" : "farther", dMin,
                          dMax);
        out.emplace_back(line);
    }
    const char* names[4] = {"top left", "top right", "bottom left", "bottom right"};
    for (size_t q = 0; q < 4; ++q)
        if (quarters_[q] < options_.quarterPoints) out.push_back(std::string("towards the picture's ") + names[q]);
    return out;
}

}  // namespace keystone::vision
