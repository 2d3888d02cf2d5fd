// The particle filter over the screen plane (seed 000, Part 2), as a
// template over its scalar type: float on boards with an FPU, Q16.16
// fixed point (vision/planar/fixed_point.hpp) on boards without one.
//
// State: PlaneState (p, q, w), see plane_state.hpp.
// Dynamics: a random walk, p and q with sigmaSlope per frame, w with
//   sigmaDepth * w per frame (hand-held motion has no useful velocity prior
//   at 30 Hz: tremor reverses it every few frames).
// Observation: each particle's green frame - rays through sample points on
//   the projector image's four outer sides, fixed in the camera frame
//   because projector and camera are rigidly mounted - is cut with the
//   particle's plane, projected into the camera through the lens model and
//   looked up in a binary edge map. A side's likelihood is the fraction of
//   its sample points that fall on edge pixels; the particle's score is the
//   sum over the four sides, as in the seed, and its weight
//   exp(sharpness * (score - best score)).
// Resampling: systematic, every frame.
//
// No heap allocation after construction; all randomness from an integer
// generator with an explicit seed, so float and fixed point see the same
// random stream.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "vision/camera.hpp"
#include "vision/planar/fixed_point.hpp"
#include "vision/planar/plane_state.hpp"
#include "vision/planar/rng.hpp"

namespace keystone::vision {

struct ParticleFilterConfig {
    int particles = 200;
    int samplesPerSide = 24;
    double sigmaSlope = 0.02;    // per frame, in slope units (0.02 ~ 1.1 degrees at frontal)
    double sigmaDepth = 0.015;   // per frame, fraction of w
    double sharpness = 12.0;     // weight = exp(sharpness * (score - best))
    double initSpreadSlope = 0.05;
    double initSpreadDepth = 0.04;
    uint64_t seed = 0x6b657973746f6e65ULL;
};

// The edge map the particles are scored against: binary (non-zero = edge),
// 8-bit, at `scale` times the camera resolution.
struct EdgeMapView {
    const uint8_t* data = nullptr;
    int width = 0;
    int height = 0;
    int stride = 0;
    double scale = 1.0;
};

struct FilterScore {
    double best = 0;  // best particle's score / 4: 1 = every sample point on an edge
    double mean = 0;  // weighted mean score / 4
};

template <typename S>
class ParticleFilter {
    using T = ScalarTraits<S>;

public:
    ParticleFilter(const ProCamPair& pair, const ParticleFilterConfig& config)
        : config_(config), rng_(config.seed) {
        const int n = config.particles;
        for (auto* v : {&p_, &q_, &w_, &p2_, &q2_, &w2_, &weight_}) v->resize(static_cast<size_t>(n));
        hits_.resize(static_cast<size_t>(n));
        const int perSide = config.samplesPerSide;
        rays_.resize(static_cast<size_t>(4 * perSide));
        weightTable_.resize(static_cast<size_t>(4 * perSide + 1));
        for (int k = 0; k <= 4 * perSide; ++k)
            weightTable_[static_cast<size_t>(k)] = T::from(std::exp(-config.sharpness * k / perSide));
        sigmaSlope_ = T::from(config.sigmaSlope);
        sigmaDepth_ = T::from(config.sigmaDepth);

        // Sample rays on the projector image's outer boundary, in the camera
        // frame, from the projector centre. Side order: top, right, bottom,
        // left; samples at the centres of equal segments, corners excluded.
        const double W = pair.projector.width, H = pair.projector.height;
        const Eigen::Vector2d corner[4] = {{-0.5, -0.5}, {W - 0.5, -0.5}, {W - 0.5, H - 0.5}, {-0.5, H - 0.5}};
        const Eigen::Matrix3d KpInv = pair.projector.K.inverse();
        for (int side = 0; side < 4; ++side) {
            for (int i = 0; i < perSide; ++i) {
                const double a = (i + 0.5) / perSide;
                const Eigen::Vector2d xp = (1 - a) * corner[side] + a * corner[(side + 1) % 4];
                const Eigen::Vector3d r = pair.R.transpose() * (KpInv * Eigen::Vector3d(xp.x(), xp.y(), 1));
                rays_[static_cast<size_t>(side * perSide + i)] = {T::from(r.x()), T::from(r.y()), T::from(r.z())};
            }
        }
        const Eigen::Vector3d c = pair.projectorCentre();
        centre_ = {T::from(c.x()), T::from(c.y()), T::from(c.z())};
        const auto& K = pair.camera.K;
        const auto& k = pair.camera.distortion;
        camera_ = {K(0, 0), K(0, 1), K(0, 2), K(1, 1), K(1, 2), k.k1, k.k2, k.p1, k.p2, k.k3};
    }

    const ParticleFilterConfig& config() const { return config_; }
    int size() const { return config_.particles; }

    // Scatters the particles around a state (spread = the config's initial
    // spread times `spreadScale`).
    void reset(const PlaneState& centre, double spreadScale = 1.0) {
        const S sp = T::from(config_.initSpreadSlope * spreadScale);
        const S sd = T::from(config_.initSpreadDepth * spreadScale);
        const S p = T::from(centre.p), q = T::from(centre.q), w = T::from(centre.w);
        for (int i = 0; i < size(); ++i) {
            p_[i] = p + sp * gaussian();
            q_[i] = q + sp * gaussian();
            w_[i] = w + sd * w * gaussian();
        }
        const S uniform = T::from(1.0 / size());
        for (auto& x : weight_) x = uniform;
    }

    void predict() {
        for (int i = 0; i < size(); ++i) {
            p_[i] += sigmaSlope_ * gaussian();
            q_[i] += sigmaSlope_ * gaussian();
            w_[i] += sigmaDepth_ * w_[i] * gaussian();
        }
    }

    // Scores every particle against the edge map and sets the weights.
    FilterScore update(const EdgeMapView& edges) {
        const int perSide = config_.samplesPerSide;
        const Intrinsics in = scaledIntrinsics(edges.scale);
        int best = 0;
        for (int i = 0; i < size(); ++i) {
            hits_[i] = countHits(p_[i], q_[i], w_[i], edges, in, perSide);
            if (hits_[i] > best) best = hits_[i];
        }
        // Weights from a table indexed by the hit deficit: integers in, so
        // the float and fixed builds weigh identically up to rounding.
        S total = T::from(0);
        double meanHits = 0;
        for (int i = 0; i < size(); ++i) {
            weight_[i] = weightTable_[static_cast<size_t>(best - hits_[i])];
            total += weight_[i];
        }
        for (int i = 0; i < size(); ++i) meanHits += T::toDouble(weight_[i]) * hits_[i];
        meanHits /= T::toDouble(total);
        total_ = total;
        return {static_cast<double>(best) / (4 * perSide), meanHits / (4 * perSide)};
    }

    // Weighted mean state.
    PlaneState estimate() const {
        S sp = T::from(0), sq = T::from(0), sw = T::from(0), total = T::from(0);
        for (int i = 0; i < size(); ++i) {
            sp += weight_[i] * p_[i];
            sq += weight_[i] * q_[i];
            sw += weight_[i] * w_[i];
            total += weight_[i];
        }
        return {T::toDouble(sp / total), T::toDouble(sq / total), T::toDouble(sw / total)};
    }

    // Systematic resampling: one uniform offset, N evenly spaced pointers
    // into the cumulative weights. O(N), low variance.
    void resample() {
        const int n = size();
        const S step = total_ / T::from(static_cast<double>(n));
        S pointer = step * T::fromQ16Raw(rng_.uniformQ16());
        S cumulative = weight_[0];
        int j = 0;
        for (int i = 0; i < n; ++i) {
            while (cumulative < pointer && j < n - 1) cumulative += weight_[++j];
            p2_[i] = p_[j];
            q2_[i] = q_[j];
            w2_[i] = w_[j];
            pointer += step;
        }
        p_.swap(p2_);
        q_.swap(q2_);
        w_.swap(w2_);
        const S uniform = T::from(1.0 / n);
        for (auto& x : weight_) x = uniform;
        total_ = T::from(1.0);
    }

    // Moves the whole cloud by a state offset (used to hand the filter the
    // sub-pixel refinement's result without losing its spread).
    void shift(const PlaneState& delta) {
        const S dp = T::from(delta.p), dq = T::from(delta.q), dw = T::from(delta.w);
        for (int i = 0; i < size(); ++i) {
            p_[i] += dp;
            q_[i] += dq;
            w_[i] += dw;
        }
    }

    // Hit count of one state (for tests and diagnostics).
    int hitsFor(const PlaneState& s, const EdgeMapView& edges) const {
        return countHits(T::from(s.p), T::from(s.q), T::from(s.w), edges, scaledIntrinsics(edges.scale),
                         config_.samplesPerSide);
    }

private:
    struct Intrinsics {
        S fx, skew, cx, fy, cy, k1, k2, p1, p2, k3;
    };
    struct CameraDouble {
        double fx, skew, cx, fy, cy, k1, k2, p1, p2, k3;
    };

    Intrinsics scaledIntrinsics(double scale) const {
        // Pixel centres stay at integers: x_s = scale * (x + 0.5) - 0.5.
        const auto& c = camera_;
        return {T::from(c.fx * scale), T::from(c.skew * scale), T::from((c.cx + 0.5) * scale - 0.5),
                T::from(c.fy * scale), T::from((c.cy + 0.5) * scale - 0.5), T::from(c.k1), T::from(c.k2),
                T::from(c.p1),         T::from(c.p2),         T::from(c.k3)};
    }

    S gaussian() { return T::fromQ16Raw(rng_.gaussianQ16()); }

    // Cuts each sample ray with the plane m . X = 1, m = (p, q, 1) / w:
    //   X = c + lambda r,  lambda = (1 - m . c) / (m . r),
    // projects X with the distorted camera model, and counts edge hits.
    int countHits(S p, S q, S w, const EdgeMapView& edges, const Intrinsics& in, int perSide) const {
        const S one = T::from(1.0), two = T::from(2.0), zero = T::from(0.0);
        if (!(w > zero)) return 0;
        const S mx = p / w, my = q / w, mz = one / w;
        const S num = one - (mx * centre_[0] + my * centre_[1] + mz * centre_[2]);
        const S minDen = T::from(1e-3), minZ = T::from(0.05);
        int total = 0;
        const int nRays = 4 * perSide;
        for (int k = 0; k < nRays; ++k) {
            const auto& r = rays_[static_cast<size_t>(k)];
            const S den = mx * r[0] + my * r[1] + mz * r[2];
            if (!(den > minDen)) continue;
            const S lambda = num / den;
            const S Z = centre_[2] + lambda * r[2];
            if (!(Z > minZ)) continue;
            const S invZ = one / Z;
            const S x = (centre_[0] + lambda * r[0]) * invZ;
            const S y = (centre_[1] + lambda * r[1]) * invZ;
            const S r2 = x * x + y * y;
            const S radial = one + r2 * (in.k1 + r2 * (in.k2 + r2 * in.k3));
            const S xy = x * y;
            const S xd = x * radial + two * in.p1 * xy + in.p2 * (r2 + two * x * x);
            const S yd = y * radial + in.p1 * (r2 + two * y * y) + two * in.p2 * xy;
            const int u = T::floorInt(in.fx * xd + in.skew * yd + in.cx + T::from(0.5));
            const int v = T::floorInt(in.fy * yd + in.cy + T::from(0.5));
            if (u < 0 || v < 0 || u >= edges.width || v >= edges.height) continue;
            total += edges.data[v * edges.stride + u] != 0;
        }
        return total;
    }

    ParticleFilterConfig config_;
    Xoshiro128 rng_;
    std::vector<S> p_, q_, w_, p2_, q2_, w2_, weight_;
    std::vector<int> hits_;
    std::vector<std::array<S, 3>> rays_;
    std::vector<S> weightTable_;
    std::array<S, 3> centre_{};
    CameraDouble camera_{};
    S sigmaSlope_{}, sigmaDepth_{}, total_{};
};

}  // namespace keystone::vision
