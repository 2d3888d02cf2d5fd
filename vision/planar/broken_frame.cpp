#include "vision/planar/broken_frame.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "vision/homography.hpp"

namespace keystone::vision {

BrokenFrameCheck::BrokenFrameCheck(const ProCamPair& pair, BrokenFrameConfig config, int pointsPerSide)
    : pair_(pair), config_(config) {
    // Outer-edge and band-centre points of a side: at most two per sample.
    for (auto& p : points_) p.reserve(static_cast<size_t>(2 * pointsPerSide));
}

SideStep BrokenFrameCheck::largestStep(std::vector<Point>* points) const {
    SideStep best;
    const size_t n = points->size();
    if (n < static_cast<size_t>(config_.minPoints)) return best;
    std::sort(points->begin(), points->end(), [](const Point& a, const Point& b) { return a.u < b.u; });
    const std::vector<Point>& p = *points;
    // Sums over all points, and over the part past the split (from the end
    // down), for the normal equations of r = a + b u + c [i >= k].
    double Su = 0, Suu = 0, Sr = 0, Sur = 0, Srr = 0;
    for (const Point& q : p) {
        Su += q.u;
        Suu += q.u * q.u;
        Sr += q.r;
        Sur += q.u * q.r;
        Srr += q.r * q.r;
    }
    const size_t minPart = std::max<size_t>(6, static_cast<size_t>(config_.minPart * static_cast<double>(n)));
    double R1 = 0, Ru = 0, Rr = 0, bestRss = 1e300;
    Eigen::Matrix3d bestInverse = Eigen::Matrix3d::Zero();
    double bestC = 0;
    size_t bestK = 0;
    for (size_t k = n; k-- > minPart;) {
        R1 += 1;
        Ru += p[k].u;
        Rr += p[k].r;
        if (n - k < minPart) continue;
        Eigen::Matrix3d A;
        A << static_cast<double>(n), Su, R1, Su, Suu, Ru, R1, Ru, R1;
        const Eigen::Vector3d b(Sr, Sur, Rr);
        const Eigen::Matrix3d Ainv = A.inverse();
        const Eigen::Vector3d x = Ainv * b;
        const double rss = Srr - x.dot(b);
        if (rss < bestRss) {
            bestRss = rss;
            bestInverse = Ainv;
            bestC = x(2);
            bestK = k;
        }
    }
    if (bestK == 0) return best;
    const double sigma = std::sqrt(std::max(0.0, bestRss) / static_cast<double>(n - 3));
    const double se = sigma * std::sqrt(std::max(0.0, bestInverse(2, 2)));
    // The parallax at the split: mean over the four points around it.
    double g = 0;
    const size_t from = bestK >= 2 ? bestK - 2 : 0, to = std::min(n, bestK + 2);
    for (size_t i = from; i < to; ++i) g += p[i].g;
    g /= static_cast<double>(to - from);
    best.found = true;
    best.at = 0.5 * (p[bestK - 1].u + p[bestK].u);
    best.stepPx = bestC;
    best.sigmas = se > 0 ? std::abs(bestC) / se : 0.0;
    best.depth = std::abs(g) >= config_.minParallaxPx ? 0.01 * bestC / g : 0.0;
    return best;
}

bool BrokenFrameCheck::broken(const std::vector<EdgeRefiner::Observation>& observations,
                              const std::array<Eigen::Vector3d, 8>& projectorLines, const PlaneState& s) {
    steps_ = {};
    if (!config_.enabled) return false;
    const Eigen::Matrix3d H = planeInducedHomography(pair_, s.toPlane());
    const Eigen::Matrix3d Hinv = H.inverse();
    PlaneState deeper = s;
    deeper.w *= 1.01;
    // Camera point -> the same projector point on the plane 1% deeper.
    const Eigen::Matrix3d M = planeInducedHomography(pair_, deeper.toPlane()) * Hinv;
    const Eigen::Matrix3d Hinv_t = Hinv.transpose();
    std::array<Eigen::Vector3d, 8> lines;
    for (size_t i = 0; i < 8; ++i) {
        lines[i] = Hinv_t * projectorLines[i];
        lines[i] /= lines[i].head<2>().norm();
    }
    for (auto& p : points_) p.clear();
    const double W = pair_.projector.width, Hp = pair_.projector.height;
    for (const auto& o : observations) {
        const Eigen::Vector3d x = o.point.homogeneous();
        const Eigen::Vector3d& l = lines[static_cast<size_t>(o.line)];
        const Eigen::Vector3d xp = Hinv * x, x2 = M * x;
        const double u = o.side % 2 == 0 ? xp.x() / xp.z() / W : xp.y() / xp.z() / Hp;
        const double r = l.dot(x);
        points_[static_cast<size_t>(o.side)].push_back({u, r, l.dot(x2 / x2.z()) - r});
    }
    for (size_t side = 0; side < 4; ++side) steps_[side] = largestStep(&points_[side]);
    // Opposite sides: top and bottom (an edge across the frame, up the
    // wall), right and left (one along it).
    for (size_t a = 0; a < 2; ++a) {
        const SideStep &s1 = steps_[a], &s2 = steps_[a + 2];
        if (!s1.found || !s2.found) continue;
        if (s1.sigmas < config_.minSigmas || s2.sigmas < config_.minSigmas) continue;
        if (std::abs(s1.depth) < config_.minDepthStep || std::abs(s2.depth) < config_.minDepthStep) continue;
        if ((s1.depth > 0) != (s2.depth > 0)) continue;
        const double ratio = std::abs(s1.depth / s2.depth);
        if (ratio > config_.maxDepthRatio || ratio < 1 / config_.maxDepthRatio) continue;
        if (std::abs(s1.at - s2.at) > config_.maxApart) continue;
        return true;
    }
    return false;
}

}  // namespace keystone::vision
