#include "vision/planar/refine.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "vision/homography.hpp"

namespace keystone::vision {

EdgeRefiner::EdgeRefiner(const ProCamPair& pair, RefineConfig config) : pair_(pair), config_(config) {
    const double W = pair.projector.width, H = pair.projector.height;
    // Outer sides of the projector image (top, right, bottom, left) as lines
    // a u + b v + c = 0 in projector pixels.
    sideLines_ = {Eigen::Vector3d(0, 1, 0.5), Eigen::Vector3d(1, 0, -(W - 0.5)), Eigen::Vector3d(0, 1, -(H - 0.5)),
                  Eigen::Vector3d(1, 0, 0.5)};
    const Eigen::Vector2d corner[4] = {{-0.5, -0.5}, {W - 0.5, -0.5}, {W - 0.5, H - 0.5}, {-0.5, H - 0.5}};
    const Eigen::Vector2d outward[4] = {{0, -1}, {1, 0}, {0, 1}, {-1, 0}};
    const int n = config.pointsPerSide;
    for (int side = 0; side < 4; ++side) {
        for (int i = 0; i < n; ++i) {
            // Keep 6% away from the corners, where the neighbouring side's
            // edge would enter the profile.
            const double a = 0.06 + 0.88 * (i + 0.5) / n;
            samples_.emplace_back((1 - a) * corner[side] + a * corner[(side + 1) % 4], outward[side]);
            sampleSide_.push_back(side);
        }
    }
    for (int v = 0; v < 256; ++v) linear_[v] = static_cast<float>(std::pow(v / 255.0, config.gamma));
    observations_.reserve(samples_.size());
}

Eigen::Vector2d EdgeRefiner::sample(const cv::Mat& bgr, double x, double y) const {
    // Bilinear over the four neighbours, each taken to linear light first.
    const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    if (x0 < 0 || y0 < 0 || x0 + 1 >= bgr.cols || y0 + 1 >= bgr.rows) return {NAN, NAN};
    const double fx = x - x0, fy = y - y0;
    auto at = [&](int xx, int yy) {
        const uint8_t* p = bgr.ptr<uint8_t>(yy) + 3 * xx;
        const double rb = 0.5 * (linear_[p[0]] + linear_[p[2]]);
        return Eigen::Vector2d(linear_[p[1]] - rb, rb);
    };
    return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) +
           fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
}

int EdgeRefiner::observe(const cv::Mat& bgr, const PlaneState& state, double searchPx) {
    observations_.clear();
    const Eigen::Matrix3d H = planeInducedHomography(pair_, state.toPlane());
    const auto& cam = pair_.camera;
    constexpr double kStep = 0.5;
    const double plateau = 3.0;  // how far past the edge to look for the two levels
    const int half = static_cast<int>(std::ceil((searchPx + plateau) / kStep));
    profile_.resize(static_cast<size_t>(2 * half + 1));
    albedo_.resize(static_cast<size_t>(2 * half + 1));
    for (size_t s = 0; s < samples_.size(); ++s) {
        const auto& [xp, outward] = samples_[s];
        const Eigen::Vector2d c0 = cam.distort(applyHomography(H, xp));
        const Eigen::Vector2d c1 = cam.distort(applyHomography(H, xp + outward));
        Eigen::Vector2d normal = c1 - c0;
        const double len = normal.norm();
        if (!(len > 1e-6)) continue;
        normal /= len;
        bool inside = true;
        for (int k = -half; k <= half && inside; ++k) {
            const Eigen::Vector2d q = c0 + (k * kStep) * normal;
            const Eigen::Vector2d v = sample(bgr, q.x(), q.y());
            if (std::isnan(v.x())) inside = false;
            profile_[static_cast<size_t>(k + half)] = v.x();
            albedo_[static_cast<size_t>(k + half)] = v.y();
        }
        if (!inside) continue;
        // Steepest drop from inside (green) to outside (wall) within the
        // search range.
        int best = -1;
        double bestDrop = 0;
        const int range = static_cast<int>(std::ceil(searchPx / kStep));
        for (int k = half - range; k <= half + range; ++k) {
            const double drop = profile_[static_cast<size_t>(k - 1)] - profile_[static_cast<size_t>(k + 1)];
            if (drop > bestDrop) {
                bestDrop = drop;
                best = k;
            }
        }
        if (best < 0) continue;
        const int reach = static_cast<int>(plateau / kStep);
        double hi = -1e9, lo = 1e9;
        for (int k = std::max(0, best - reach); k <= best; ++k) hi = std::max(hi, profile_[static_cast<size_t>(k)]);
        for (int k = best; k <= std::min(2 * half, best + reach); ++k) lo = std::min(lo, profile_[static_cast<size_t>(k)]);
        if (hi - lo < config_.minStep) continue;
        // Only a clean step is trusted: where the wall's albedo changes
        // within the blur of the edge (a print, a picture frame's moulding)
        // the halfway point moves off the projector's edge. The projector's
        // light magnifies such albedo changes on the green side, so a plateau
        // that is not flat on either side marks the point as unusable.
        const int flat = static_cast<int>(std::ceil(1.5 / kStep));
        double inMin = 1e9, inMax = -1e9, outMin = 1e9, outMax = -1e9;
        for (int k = std::max(0, best - reach); k <= best - flat; ++k) {
            inMin = std::min(inMin, profile_[static_cast<size_t>(k)]);
            inMax = std::max(inMax, profile_[static_cast<size_t>(k)]);
        }
        for (int k = best + flat; k <= std::min(2 * half, best + reach); ++k) {
            outMin = std::min(outMin, profile_[static_cast<size_t>(k)]);
            outMax = std::max(outMax, profile_[static_cast<size_t>(k)]);
        }
        const double tolerance = config_.maxPlateauVariation * (hi - lo);
        if (inMax - inMin > tolerance || outMax - outMin > tolerance) continue;
        // The green frame lights G only: R and B see the wall under ambient
        // light alone, so they show an albedo edge (a door casing, a picture
        // frame) and never the projector's. An albedo change across the
        // edge would move the halfway point; such points are dropped.
        double albedoIn = 0, albedoOut = 0;
        int nIn = 0, nOut = 0;
        for (int k = std::max(0, best - reach); k < best; ++k, ++nIn) albedoIn += albedo_[static_cast<size_t>(k)];
        for (int k = best + 1; k <= std::min(2 * half, best + reach); ++k, ++nOut)
            albedoOut += albedo_[static_cast<size_t>(k)];
        albedoIn /= std::max(1, nIn);
        albedoOut /= std::max(1, nOut);
        if (std::abs(albedoIn - albedoOut) > config_.maxAlbedoChange * std::max(albedoIn, albedoOut)) continue;
        // Halfway crossing nearest the steepest point, linearly interpolated.
        const double mid = 0.5 * (hi + lo);
        double crossing = NAN;
        for (int dk = 0; dk <= reach && std::isnan(crossing); ++dk) {
            for (int k : {best + dk, best - dk - 1}) {
                if (k < 0 || k + 1 > 2 * half) continue;
                const double a = profile_[static_cast<size_t>(k)], b = profile_[static_cast<size_t>(k + 1)];
                if (a >= mid && b < mid) {
                    crossing = (k + (a - mid) / (a - b)) - half;
                    break;
                }
            }
        }
        if (std::isnan(crossing)) continue;
        const Eigen::Vector2d edge = c0 + (crossing * kStep) * normal;
        observations_.push_back({cam.undistort(edge), sampleSide_[s]});
    }
    return static_cast<int>(observations_.size());
}

void EdgeRefiner::rejectOffLine() {
    // Each side of the projector image is a straight line in undistorted
    // camera pixels whatever the plane, so every side's points can be
    // checked against a line fitted to them alone. Points where the wall
    // itself has an edge or a print under the border form clusters offset
    // by a few tenths of a pixel; in the joint plane fit they would tilt all
    // four sides a little, here they stand out against their own side. The
    // consensus line comes from a search over point pairs at least a
    // quarter of the side apart, the inlier band from the consensus
    // residuals' median absolute deviation.
    std::vector<Observation> kept;
    kept.reserve(observations_.size());
    std::vector<Eigen::Vector2d> pts;
    std::vector<double> absr;
    for (int side = 0; side < 4; ++side) {
        pts.clear();
        for (const auto& o : observations_)
            if (o.side == side) pts.push_back(o.point);
        const size_t n = pts.size();
        if (n < 6) continue;
        const double band = 2 * config_.minOutlierCutPx;
        Eigen::Vector2d bestNormal = Eigen::Vector2d::UnitX();
        double bestOffset = 0, bestCost = 1e300;
        // Candidates from every stride-th point: a few hundred pairs whatever
        // the number of points.
        const size_t stride = std::max<size_t>(1, n / 24);
        for (size_t i = 0; i < n; i += stride) {
            for (size_t j = i + std::max<size_t>(1, n / 4); j < n; j += stride) {
                const Eigen::Vector2d d = pts[j] - pts[i];
                if (d.norm() < 1e-9) continue;
                const Eigen::Vector2d nrm = Eigen::Vector2d(-d.y(), d.x()).normalized();
                const double off = nrm.dot(pts[i]);
                double cost = 0;  // truncated quadratic (MSAC)
                for (const auto& p : pts) {
                    const double r = nrm.dot(p) - off;
                    cost += std::min(r * r, band * band);
                }
                if (cost < bestCost) {
                    bestCost = cost;
                    bestNormal = nrm;
                    bestOffset = off;
                }
            }
        }
        absr.resize(n);
        for (size_t i = 0; i < n; ++i) absr[i] = std::abs(bestNormal.dot(pts[i]) - bestOffset);
        std::vector<double> sorted = absr;
        std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(n / 2), sorted.end());
        const double cut = std::max(3 * 1.4826 * sorted[n / 2], config_.minOutlierCutPx);
        for (size_t i = 0; i < n; ++i)
            if (absr[i] <= cut) kept.push_back({pts[i], side});
    }
    observations_.swap(kept);
}

namespace {

// Signed distance of each observation to the image of its side.
void residuals(const ProCamPair& pair, const std::array<Eigen::Vector3d, 4>& sides, const PlaneState& s,
               const std::vector<std::pair<Eigen::Vector2d, int>>& obs, Eigen::VectorXd* r) {
    const Eigen::Matrix3d Hinv_t = planeInducedHomography(pair, s.toPlane()).inverse().transpose();
    Eigen::Vector3d lines[4];
    for (int i = 0; i < 4; ++i) {
        lines[i] = Hinv_t * sides[static_cast<size_t>(i)];
        lines[i] /= lines[i].head<2>().norm();
    }
    r->resize(static_cast<Eigen::Index>(obs.size()));
    for (size_t i = 0; i < obs.size(); ++i)
        (*r)(static_cast<Eigen::Index>(i)) = lines[obs[i].second].dot(obs[i].first.homogeneous());
}

}  // namespace

bool EdgeRefiner::fit(PlaneState* state, int iterations) {
    if (observations_.size() < 12) return false;
    std::vector<std::pair<Eigen::Vector2d, int>> obs;
    obs.reserve(observations_.size());
    for (const auto& o : observations_) obs.emplace_back(o.point, o.side);
    Eigen::VectorXd r, rp, rm;
    Eigen::MatrixXd J(static_cast<Eigen::Index>(obs.size()), 3);
    PlaneState s = *state;
    for (int it = 0; it < iterations; ++it) {
        residuals(pair_, sideLines_, s, obs, &r);
        // Central differences: three parameters, cheap, and exact enough
        // for Gauss-Newton (the residuals are smooth in the state).
        const double steps[3] = {1e-5, 1e-5, 1e-5 * s.w};
        for (int j = 0; j < 3; ++j) {
            PlaneState a = s, b = s;
            double* pa = j == 0 ? &a.p : j == 1 ? &a.q : &a.w;
            double* pb = j == 0 ? &b.p : j == 1 ? &b.q : &b.w;
            *pa += steps[j];
            *pb -= steps[j];
            residuals(pair_, sideLines_, a, obs, &rp);
            residuals(pair_, sideLines_, b, obs, &rm);
            J.col(j) = (rp - rm) / (2 * steps[j]);
        }
        // Huber weights.
        Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
        Eigen::Vector3d g = Eigen::Vector3d::Zero();
        for (Eigen::Index i = 0; i < r.size(); ++i) {
            const double a = std::abs(r(i));
            const double w = a <= config_.huberPx ? 1.0 : config_.huberPx / a;
            A += w * J.row(i).transpose() * J.row(i);
            g += w * J.row(i).transpose() * r(i);
        }
        A.diagonal() *= 1.0 + 1e-9;
        const Eigen::Vector3d delta = A.ldlt().solve(-g);
        if (!delta.allFinite()) return false;
        s.p += delta(0);
        s.q += delta(1);
        s.w += delta(2);
        if (!(s.w > 0)) return false;
        if (std::abs(delta(0)) < 1e-7 && std::abs(delta(1)) < 1e-7 && std::abs(delta(2)) < 1e-7 * s.w) break;
    }
    *state = s;
    return true;
}

RefineResult EdgeRefiner::refine(const cv::Mat& bgr, const PlaneState& initial) {
    RefineResult result;
    result.state = initial;
    PlaneState s = initial;
    if (observe(bgr, s, config_.searchPx) < 12 || !fit(&s, config_.iterations)) return result;
    if (observe(bgr, s, config_.finalSearchPx) < 12) return result;
    rejectOffLine();
    if (!fit(&s, config_.iterations)) return result;
    // Huber weights bound an outlier's pull but do not remove it; a few
    // edge points caught on something else (a picture frame touching the
    // border, a green patch of content) still tilt the plane by degrees
    // while moving the corners by a tenth of a pixel. Drop every point
    // beyond three robust sigmas (MAD) of the fit and fit once more.
    Eigen::VectorXd r;
    std::vector<std::pair<Eigen::Vector2d, int>> obs;
    for (const auto& o : observations_) obs.emplace_back(o.point, o.side);
    residuals(pair_, sideLines_, s, obs, &r);
    {
        std::vector<double> absr(static_cast<size_t>(r.size()));
        for (Eigen::Index i = 0; i < r.size(); ++i) absr[static_cast<size_t>(i)] = std::abs(r(i));
        std::nth_element(absr.begin(), absr.begin() + static_cast<std::ptrdiff_t>(absr.size() / 2), absr.end());
        const double sigma = 1.4826 * absr[absr.size() / 2];
        const double cut = std::max(3 * sigma, config_.minOutlierCutPx);
        size_t kept = 0;
        for (size_t i = 0; i < observations_.size(); ++i)
            if (std::abs(r(static_cast<Eigen::Index>(i))) <= cut) observations_[kept++] = observations_[i];
        observations_.resize(kept);
        if (!fit(&s, config_.iterations)) return result;
        obs.clear();
        for (const auto& o : observations_) obs.emplace_back(o.point, o.side);
        residuals(pair_, sideLines_, s, obs, &r);
    }
    double sum = 0;
    for (Eigen::Index i = 0; i < r.size(); ++i) {
        if (std::abs(r(i)) < 1.0) {
            ++result.inliers;
            sum += r(i) * r(i);
        }
    }
    result.points = static_cast<int>(obs.size());
    result.rmsPx = result.inliers ? std::sqrt(sum / result.inliers) : 0;
    result.fraction = static_cast<double>(result.inliers) / static_cast<double>(samples_.size());
    result.state = s;
    result.ok = true;
    return result;
}

}  // namespace keystone::vision
