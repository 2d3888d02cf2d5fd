#include "vision/planar/refine.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "vision/homography.hpp"

namespace keystone::vision {

namespace {

constexpr double kStep = 0.5;     // profile sampling step along the normal, camera px
constexpr double kPlateau = 3.0;  // how far past the edge to look for the two levels, camera px

// Half the profile length in samples: the search range, the plateau past
// it and, inward, room for a thin band and its inside level.
int profileHalf(const RefineConfig& c, double searchPx) {
    return static_cast<int>(std::ceil((searchPx + kPlateau + c.thinBandPx) / kStep));
}

}  // namespace

EdgeRefiner::EdgeRefiner(const ProCamPair& pair, RefineConfig config) : pair_(pair), config_(config) {
    const double W = pair.projector.width, H = pair.projector.height;
    // Outer sides of the projector image (top, right, bottom, left) as lines
    // a u + b v + c = 0 in projector pixels.
    const double g = 0.5 * config.greenFramePx;
    sideLines_ = {Eigen::Vector3d(0, 1, 0.5),           Eigen::Vector3d(0, 1, 0.5 - g),
                  Eigen::Vector3d(1, 0, -(W - 0.5)),    Eigen::Vector3d(1, 0, -(W - 0.5 - g)),
                  Eigen::Vector3d(0, 1, -(H - 0.5)),    Eigen::Vector3d(0, 1, -(H - 0.5 - g)),
                  Eigen::Vector3d(1, 0, 0.5),           Eigen::Vector3d(1, 0, 0.5 - g)};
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
    for (int v = 0; v <= kFine; ++v) linearFine_[v] = static_cast<float>(std::pow(static_cast<double>(v) / kFine, config.gamma));
    const size_t n4 = samples_.size();
    for (auto* v : {&observations_, &kept_, &lineObservations_}) v->reserve(n4);
    albedoChecks_.reserve(n4);
    ridgeLeaks_.reserve(n4);
    observedSamples_.reserve(n4);
    points_.reserve(n4);
    for (auto* v : {&residual_, &absResidual_, &sorted_}) v->reserve(n4);
    inView_.assign(4, 0);
    found_.assign(n4, 2);
    const size_t longest = static_cast<size_t>(2 * profileHalf(config, std::max(config.searchPx, config.finalSearchPx)) + 1);
    for (auto* v : {&profile_, &albedo_, &luma_, &nonGreen_}) v->reserve(longest);
}

Eigen::Vector4d EdgeRefiner::sample(const cv::Mat& bgr, double x, double y) const {
    // Bilinear over the four neighbours, each taken to linear light first
    // (the luma terms stay encoded: they are linear in the decoded values).
    const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    if (x0 < 0 || y0 < 0 || x0 + 1 >= bgr.cols || y0 + 1 >= bgr.rows) return Eigen::Vector4d::Constant(NAN);
    const double fx = x - x0, fy = y - y0;
    auto at = [&](int xx, int yy) {
        const uint8_t* p = bgr.ptr<uint8_t>(yy) + 3 * xx;
        const double rb = 0.5 * (linear_[p[0]] + linear_[p[2]]);
        const double nonGreen = (0.299 / 255) * p[2] + (0.114 / 255) * p[0];
        return Eigen::Vector4d(linear_[p[1]] - rb, rb, nonGreen + (0.587 / 255) * p[1], nonGreen);
    };
    return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) +
           fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
}

bool EdgeRefiner::observeRidge(double bandPx, int half, double searchPx, double* crossing, int* line,
                               AlbedoCheck* albedo) const {
    // Offsets along the outward normal from the predicted outer edge: index
    // k is at (k - half) kStep px; the band is predicted over [-bandPx, 0].
    const int last = 2 * half;
    auto index = [&](double t) { return static_cast<int>(std::lround(t / kStep)) + half; };
    const int from = std::max(1, index(-0.5 * bandPx - searchPx)), to = std::min(last - 1, index(-0.5 * bandPx + searchPx));
    int peak = -1;
    double hi = -1e9;
    for (int k = from; k <= to; ++k) {
        if (profile_[static_cast<size_t>(k)] > hi) {
            hi = profile_[static_cast<size_t>(k)];
            peak = k;
        }
    }
    if (peak < 0) return false;
    const double t = (peak - half) * kStep;
    // The two base levels, 1.5-3 px beyond each predicted flank.
    auto level = [&](double a, double b, double* lo, double* hiOut) {
        int ka = std::clamp(index(std::min(a, b)), 0, last), kb = std::clamp(index(std::max(a, b)), 0, last);
        double sum = 0, mn = 1e9, mx = -1e9;
        for (int k = ka; k <= kb; ++k) {
            const double v = profile_[static_cast<size_t>(k)];
            sum += v;
            mn = std::min(mn, v);
            mx = std::max(mx, v);
        }
        *lo = mn;
        *hiOut = mx;
        return sum / (kb - ka + 1);
    };
    double outMin, outMax, inMin, inMax;
    const double outside = level(t + 0.5 * bandPx + 1.5, t + 0.5 * bandPx + kPlateau, &outMin, &outMax);
    const double inside = level(t - 0.5 * bandPx - 1.5, t - 0.5 * bandPx - kPlateau, &inMin, &inMax);
    if (hi - outside < config_.minStep) return false;
    if (outMax - outMin > config_.maxPlateauVariation * (hi - outside)) return false;
    // The band is lit in G only: R + B under it is the wall's as outside.
    const double albedoBand = albedo_[static_cast<size_t>(peak)];
    double albedoOut = 0;
    {
        const int ka = std::clamp(index(t + 0.5 * bandPx + 1.5), 0, last), kb = std::clamp(index(t + 0.5 * bandPx + kPlateau), 0, last);
        for (int k = ka; k <= kb; ++k) albedoOut += albedo_[static_cast<size_t>(k)];
        albedoOut /= (kb - ka + 1);
    }
    *albedo = {albedoBand, albedoOut, hi - outside, true};
    // Each flank at half the height above its own base.
    auto flank = [&](double base, int dir) {
        const double mid = 0.5 * (hi + base);
        for (int k = peak; k + dir >= 0 && k + dir <= last; k += dir) {
            const double a = profile_[static_cast<size_t>(k)], b = profile_[static_cast<size_t>(k + dir)];
            if (a >= mid && b < mid) return (k + dir * (a - mid) / (a - b)) - half;
            if (std::abs(k - peak) * kStep > bandPx + 2.0) break;
        }
        return std::numeric_limits<double>::quiet_NaN();
    };
    const double outer = flank(outside, +1);
    if (std::isnan(outer)) return false;
    const double inner = hi - inside >= config_.minStep ? flank(inside, -1) : std::numeric_limits<double>::quiet_NaN();
    if (!std::isnan(inner)) {
        // The full width at half height of a blurred band is at least its
        // width and grows with the blur; far wider is not this band.
        const double width = (outer - inner) * kStep;
        if (width < 0.5 * bandPx || width > bandPx + std::max(1.5, 0.5 * bandPx)) return false;
        *crossing = 0.5 * (outer + inner);
        *line = 1;
    } else {
        // Green content up to the band's inner edge: only the outer flank.
        *crossing = outer;
        *line = 0;
    }
    return true;
}

int EdgeRefiner::observe(const cv::Mat& bgr, const PlaneState& state, double searchPx) {
    return observe(bgr, planeInducedHomography(pair_, state.toPlane()), searchPx);
}

int EdgeRefiner::observe(const cv::Mat& bgr, const Eigen::Matrix3d& H, double searchPx) {
    observations_.clear();
    albedoChecks_.clear();
    observedSamples_.clear();
    std::fill(inView_.begin(), inView_.end(), 0);
    std::fill(found_.begin(), found_.end(), uint8_t{2});
    const auto& cam = pair_.camera;
    const double plateau = kPlateau;
    const int halfThin = profileHalf(config_, searchPx);
    const int halfStep = static_cast<int>(std::ceil((searchPx + plateau) / kStep));
    for (auto* v : {&profile_, &albedo_, &luma_, &nonGreen_}) v->resize(static_cast<size_t>(2 * halfThin + 1));
    for (size_t s = 0; s < samples_.size(); ++s) {
        const auto& [xp, outward] = samples_[s];
        const Eigen::Vector2d c0 = cam.distort(applyHomography(H, xp));
        const Eigen::Vector2d c1 = cam.distort(applyHomography(H, xp + outward));
        Eigen::Vector2d normal = c1 - c0;
        const double len = normal.norm();
        if (!(len > 1e-6)) continue;
        normal /= len;
        // The band's width here, camera px, where the plane puts its inner edge.
        const Eigen::Vector2d cIn = cam.distort(applyHomography(H, xp - config_.greenFramePx * outward));
        const double bandPx = -(cIn - c0).dot(normal);
        const bool thin = bandPx > 0 && bandPx < config_.thinBandPx;
        const int half = thin ? halfThin : halfStep;
        bool inside = true;
        for (int k = -half; k <= half && inside; ++k) {
            const Eigen::Vector2d q = c0 + (k * kStep) * normal;
            const Eigen::Vector4d v = sample(bgr, q.x(), q.y());
            if (std::isnan(v.x())) inside = false;
            profile_[static_cast<size_t>(k + half)] = v.x();
            albedo_[static_cast<size_t>(k + half)] = v.y();
            luma_[static_cast<size_t>(k + half)] = v.z();
            nonGreen_[static_cast<size_t>(k + half)] = v.w();
        }
        if (!inside) continue;
        ++inView_[static_cast<size_t>(sampleSide_[s])];
        found_[s] = 0;
        if (thin) {
            double crossing = 0;
            int line = 0;
            AlbedoCheck albedo;
            if (!observeRidge(bandPx, half, searchPx, &crossing, &line, &albedo)) continue;
            const Eigen::Vector2d edge = c0 + (crossing * kStep) * normal;
            observations_.push_back({cam.undistort(edge), sampleSide_[s], 2 * sampleSide_[s] + line});
            albedoChecks_.push_back(albedo);
            observedSamples_.push_back(static_cast<int>(s));
            found_[s] = 1;
            continue;
        }
        // Steepest drop from inside (green) to outside (wall) within the
        // search range.
        const int range = static_cast<int>(std::ceil(searchPx / kStep));
        const auto steepest = [&] {
            int at = -1;
            double bestDrop = 0;
            for (int k = half - range; k <= half + range; ++k) {
                const double drop = profile_[static_cast<size_t>(k - 1)] - profile_[static_cast<size_t>(k + 1)];
                if (drop > bestDrop) {
                    bestDrop = drop;
                    at = k;
                }
            }
            return at;
        };
        int best = steepest();
        if (best < 0) continue;
        const int reach = static_cast<int>(plateau / kStep);
        if (forceLuma_ >= 0 ? forceLuma_ == 1 : lumaEdges_ || lumaStraighter_) {
            // Chroma subsampled: the green excess is as blurred as the
            // chroma, the luma is not. Across the edge only the projector's
            // green changes, so Y' = 0.299 R' + 0.114 B' (the wall's, taken
            // beyond the edge) + 0.587 G': G' from the luma, at full
            // resolution.
            const int ka = std::min(2 * half, best + 1), kb = std::min(2 * half, best + reach);
            double wallNonGreen = 0, wallRb = 0;
            for (int k = ka; k <= kb; ++k) {
                wallNonGreen += nonGreen_[static_cast<size_t>(k)];
                wallRb += albedo_[static_cast<size_t>(k)];
            }
            wallNonGreen /= (kb - ka + 1);
            wallRb /= (kb - ka + 1);
            for (int k = 0; k <= 2 * half; ++k) {
                const double g = std::clamp((luma_[static_cast<size_t>(k)] - wallNonGreen) / 0.587, 0.0, 1.0);
                profile_[static_cast<size_t>(k)] = encodedToLinear(g) - wallRb;
            }
            best = steepest();
            if (best < 0) continue;
        }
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
        observations_.push_back({cam.undistort(edge), sampleSide_[s], 2 * sampleSide_[s]});
        albedoChecks_.push_back({albedoIn, albedoOut, hi - lo});
        observedSamples_.push_back(static_cast<int>(s));
        found_[s] = 1;
    }
    rejectAlbedoChanges();
    return static_cast<int>(observations_.size());
}

void EdgeRefiner::rejectAlbedoChanges() {
    // The frame lights G only, so R + B under the band is the wall's albedo
    // as outside it; a change across the edge (a door casing, a picture
    // frame, a green poster) marks a point whose edge is not the
    // projector's alone. A camera that subsamples its chroma (MJPEG and
    // NV12 4:2:0, YUYV 4:2:2) mixes the band's colour with the wall's
    // around it: decoded R and B under the band carry part of its luma, in
    // proportion to the band's own contrast against the wall. That leak is
    // the camera's (its chroma filter and tone curve, not the wall's), the
    // same fraction of the green step along every side, whatever the
    // exposure; it is measured as the median ratio over the frame's points
    // and taken out before the albedo is compared. Without chroma
    // subsampling the ratio is about zero and the test is the plain one.
    const size_t n = observations_.size();
    double leak = 0;
    if (n >= static_cast<size_t>(config_.pointsPerSide / 2)) {
        sorted_.resize(n);
        for (size_t i = 0; i < n; ++i) {
            const AlbedoCheck& a = albedoChecks_[i];
            sorted_[i] = a.greenStep > 0 ? (a.band - a.outside) / a.greenStep : 0.0;
        }
        std::nth_element(sorted_.begin(), sorted_.begin() + static_cast<std::ptrdiff_t>(n / 2), sorted_.end());
        leak = std::clamp(sorted_[n / 2], -config_.maxChromaLeak, config_.maxChromaLeak);
    }
    lastChromaLeak_ = leak;
    // Where the camera leaks, the spread of the ridge points' leaks about
    // the frame's (1.4826 x their median absolute deviation): how far a
    // thin band's R+B may stray from the wall's through the chroma blocks
    // alone.
    double ridgeSpread = 0;
    if (std::abs(leak) > config_.lumaEdgeLeak) {
        ridgeLeaks_.clear();
        for (size_t i = 0; i < n; ++i) {
            const AlbedoCheck& a = albedoChecks_[i];
            if (a.ridge && a.greenStep > 0) ridgeLeaks_.push_back(std::abs((a.band - a.outside) / a.greenStep - leak));
        }
        const size_t m = ridgeLeaks_.size();
        if (m >= static_cast<size_t>(config_.pointsPerSide / 2)) {
            std::nth_element(ridgeLeaks_.begin(), ridgeLeaks_.begin() + static_cast<std::ptrdiff_t>(m / 2), ridgeLeaks_.end());
            ridgeSpread = std::min(1.4826 * ridgeLeaks_[m / 2], config_.maxChromaLeak);
        }
    }
    size_t kept = 0;
    for (size_t i = 0; i < n; ++i) {
        const AlbedoCheck& a = albedoChecks_[i];
        const double band = a.band - leak * a.greenStep;
        const double spread = a.ridge ? config_.ridgeLeakSigmas * ridgeSpread * a.greenStep : 0.0;
        if (std::abs(band - a.outside) > config_.maxAlbedoChange * std::max(band, a.outside) + spread) {
            found_[static_cast<size_t>(observedSamples_[i])] = 0;
            continue;
        }
        observations_[kept++] = observations_[i];
    }
    observations_.resize(kept);
}

void EdgeRefiner::countGaps(RefineResult* result) const {
    // A gap: at least three points in a row in view with no band, with the
    // band found before and after it on the same side.
    const int perSide = config_.pointsPerSide;
    for (int side = 0; side < 4; ++side) {
        int gaps = 0, run = 0;
        bool seen = false;
        for (int i = 0; i < perSide; ++i) {
            const uint8_t f = found_[static_cast<size_t>(side * perSide + i)];
            if (f == 1) {
                if (seen && run >= 3) ++gaps;
                seen = true;
                run = 0;
            } else if (f == 0) {
                ++run;
            }
        }
        result->sideGaps[static_cast<size_t>(side)] = gaps;
    }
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
    // residuals' median absolute deviation. Outer-edge and band-centre
    // points of a side lie on two parallel lines and are checked apart.
    kept_.clear();
    for (int line = 0; line < 8; ++line) {
        points_.clear();
        for (const auto& o : observations_)
            if (o.line == line) points_.push_back(o.point);
        const size_t n = points_.size();
        if (n < 6) continue;
        const double band = 2 * config_.minOutlierCutPx;
        Eigen::Vector2d bestNormal = Eigen::Vector2d::UnitX();
        double bestOffset = 0, bestCost = 1e300;
        // Candidates from every stride-th point: a few hundred pairs whatever
        // the number of points.
        const size_t stride = std::max<size_t>(1, n / 24);
        for (size_t i = 0; i < n; i += stride) {
            for (size_t j = i + std::max<size_t>(1, n / 4); j < n; j += stride) {
                const Eigen::Vector2d d = points_[j] - points_[i];
                if (d.norm() < 1e-9) continue;
                const Eigen::Vector2d nrm = Eigen::Vector2d(-d.y(), d.x()).normalized();
                const double off = nrm.dot(points_[i]);
                double cost = 0;  // truncated quadratic (MSAC)
                for (const auto& p : points_) {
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
        absResidual_.resize(n);
        for (size_t i = 0; i < n; ++i) absResidual_[i] = std::abs(bestNormal.dot(points_[i]) - bestOffset);
        sorted_.assign(absResidual_.begin(), absResidual_.end());
        std::nth_element(sorted_.begin(), sorted_.begin() + static_cast<std::ptrdiff_t>(n / 2), sorted_.end());
        const double cut = std::max(3 * 1.4826 * sorted_[n / 2], config_.minOutlierCutPx);
        for (size_t i = 0; i < n; ++i)
            if (absResidual_[i] <= cut) kept_.push_back({points_[i], line / 2, line});
    }
    observations_.swap(kept_);
}

void EdgeRefiner::imageLines(const PlaneState& s, std::array<Eigen::Vector3d, 8>* lines) const {
    const Eigen::Matrix3d Hinv_t = planeInducedHomography(pair_, s.toPlane()).inverse().transpose();
    for (size_t i = 0; i < 8; ++i) {
        (*lines)[i] = Hinv_t * sideLines_[i];
        (*lines)[i] /= (*lines)[i].head<2>().norm();
    }
}

void EdgeRefiner::residuals(const PlaneState& s) {
    std::array<Eigen::Vector3d, 8> lines;
    imageLines(s, &lines);
    residual_.resize(observations_.size());
    for (size_t i = 0; i < observations_.size(); ++i)
        residual_[i] = lines[static_cast<size_t>(observations_[i].line)].dot(observations_[i].point.homogeneous());
}

bool EdgeRefiner::fit(PlaneState* state, int iterations) {
    if (observations_.size() < 12) return false;
    PlaneState s = *state;
    for (int it = 0; it < iterations; ++it) {
        // Central differences: three parameters, cheap, and exact enough
        // for Gauss-Newton (the residuals are smooth in the state). The
        // lines of the seven states are computed once; each observation's
        // Jacobian row is formed on the fly, so nothing is stored per point.
        const double steps[3] = {1e-5, 1e-5, 1e-5 * s.w};
        std::array<Eigen::Vector3d, 8> at, plus[3], minus[3];
        imageLines(s, &at);
        for (int j = 0; j < 3; ++j) {
            PlaneState a = s, b = s;
            double* pa = j == 0 ? &a.p : j == 1 ? &a.q : &a.w;
            double* pb = j == 0 ? &b.p : j == 1 ? &b.q : &b.w;
            *pa += steps[j];
            *pb -= steps[j];
            imageLines(a, &plus[j]);
            imageLines(b, &minus[j]);
        }
        // Huber weights.
        Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
        Eigen::Vector3d g = Eigen::Vector3d::Zero();
        for (const auto& o : observations_) {
            const size_t l = static_cast<size_t>(o.line);
            const Eigen::Vector3d x = o.point.homogeneous();
            const double r = at[l].dot(x);
            Eigen::Vector3d row;
            for (int j = 0; j < 3; ++j) row(j) = (plus[j][l].dot(x) - minus[j][l].dot(x)) / (2 * steps[j]);
            const double a = std::abs(r);
            const double w = a <= config_.huberPx ? 1.0 : config_.huberPx / a;
            A.noalias() += w * row * row.transpose();
            g.noalias() += (w * r) * row;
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
    return refine(bgr, initial, config_.searchPx);
}

RefineResult EdgeRefiner::refine(const cv::Mat& bgr, const PlaneState& initial, double searchPx) {
    // A camera that subsamples its chroma (NV12, YUYV) blurs the green
    // excess over its chroma blocks, and the halfway point of each edge then
    // moves with the edge's phase against the block grid: the points scatter
    // by tenths of a pixel about their side, much as the luma-located ones
    // do not. Without subsampling the green excess is the better signal (it
    // takes out the wall's albedo point by point). Which one the camera
    // needs shows in the fit itself: every `compareEvery`-th call the frame
    // is refined both ways and the residuals' ratio, followed over calls,
    // chooses (the chroma leak alone does not show 4:2:0 chroma: the band's
    // interior keeps its own).
    const bool compare = config_.compareEvery > 0 && calls_++ % config_.compareEvery == 0;
    const bool luma = lumaEdges_ || lumaStraighter_;
    double otherRms = 0;
    if (compare) {
        forceLuma_ = luma ? 0 : 1;
        const RefineResult other = refineOnce(bgr, initial, searchPx, false);
        otherRms = other.ok && other.inliers >= 12 ? other.rmsPx : 0;
        forceLuma_ = -1;
    }
    RefineResult result = refineOnce(bgr, initial, searchPx, true);
    if (compare && otherRms > 0 && result.ok && result.rmsPx > 0) {
        const double lumaOverGreen = luma ? result.rmsPx / otherRms : otherRms / result.rmsPx;
        lumaPreference_ += 0.3 * (std::log(lumaOverGreen) - lumaPreference_);
        lumaStraighter_ = lumaPreference_ < (lumaStraighter_ ? -config_.lumaStraighterOff : -config_.lumaStraighterOn);
    }
    return result;
}

RefineResult EdgeRefiner::refineOnce(const cv::Mat& bgr, const PlaneState& initial, double searchPx, bool primary) {
    RefineResult result;
    result.state = initial;
    PlaneState s = initial;
    if (primary) lineObservations_.clear();
    const bool haveFirst = observe(bgr, s, std::min(searchPx, config_.searchPx)) >= 12;
    // The chroma leak is the camera's: followed over frames, it says whether
    // the next frames' edges are located in the luma.
    if (haveFirst && primary) {
        chromaLeakFilter_ += 0.3 * (lastChromaLeak_ - chromaLeakFilter_);
        lumaEdges_ = std::abs(chromaLeakFilter_) > config_.lumaEdgeLeak;
    }
    if (!haveFirst || !fit(&s, config_.iterations)) return result;
    if (observe(bgr, s, config_.finalSearchPx) < 12) return result;
    countGaps(&result);
    rejectOffLine();
    if (primary) lineObservations_ = observations_;
    if (!fit(&s, config_.iterations)) return result;
    // Huber weights bound an outlier's pull but do not remove it; a few
    // edge points caught on something else (a picture frame touching the
    // border, a green patch of content) still tilt the plane by degrees
    // while moving the corners by a tenth of a pixel. Drop every point
    // beyond three robust sigmas (MAD) of the fit and fit once more.
    residuals(s);
    if (residual_.empty()) return result;
    {
        sorted_.resize(residual_.size());
        for (size_t i = 0; i < residual_.size(); ++i) sorted_[i] = std::abs(residual_[i]);
        std::nth_element(sorted_.begin(), sorted_.begin() + static_cast<std::ptrdiff_t>(sorted_.size() / 2), sorted_.end());
        const double sigma = 1.4826 * sorted_[sorted_.size() / 2];
        const double cut = std::max(3 * sigma, config_.minOutlierCutPx);
        size_t kept = 0;
        for (size_t i = 0; i < observations_.size(); ++i)
            if (std::abs(residual_[i]) <= cut) observations_[kept++] = observations_[i];
        observations_.resize(kept);
        if (!fit(&s, config_.iterations)) return result;
        residuals(s);
    }
    double sum = 0;
    for (size_t i = 0; i < residual_.size(); ++i) {
        if (std::abs(residual_[i]) < 1.0) {
            ++result.inliers;
            ++result.sideInliers[static_cast<size_t>(observations_[i].side)];
            sum += residual_[i] * residual_[i];
        }
    }
    // Coverage of the sides: a side mostly off the camera's view does not
    // count; of those in view, the worst of the best three must be covered
    // (three sides fix the plane, so a hand or a poster over the fourth does
    // not stop it, while a candidate with two wrong sides fails).
    const int perSide = config_.pointsPerSide;
    std::array<double, 4> coverage{};
    int inViewSides = 0;
    for (size_t side = 0; side < 4; ++side) {
        if (inView_[side] < perSide / 4) continue;
        coverage[static_cast<size_t>(inViewSides++)] = static_cast<double>(result.sideInliers[side]) / inView_[side];
        if (result.sideInliers[side] >= perSide / 4) ++result.sidesSeen;
    }
    // Descending, by insertion: at most four values (std::sort on the
    // array's prefix makes GCC 12 warn of its 16-element insertion pass).
    for (int i = 1; i < inViewSides; ++i) {
        const double v = coverage[static_cast<size_t>(i)];
        int j = i;
        for (; j > 0 && coverage[static_cast<size_t>(j - 1)] < v; --j)
            coverage[static_cast<size_t>(j)] = coverage[static_cast<size_t>(j - 1)];
        coverage[static_cast<size_t>(j)] = v;
    }
    result.minSideFraction = inViewSides ? coverage[static_cast<size_t>(std::min(inViewSides, 3) - 1)] : 0.0;
    result.points = static_cast<int>(observations_.size());
    result.rmsPx = result.inliers ? std::sqrt(sum / result.inliers) : 0;
    result.fraction = static_cast<double>(result.inliers) / static_cast<double>(samples_.size());
    result.state = s;
    result.chromaLeak = lastChromaLeak_;
    result.ok = true;
    return result;
}

}  // namespace keystone::vision
