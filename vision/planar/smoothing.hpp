// Temporal smoothing of the correction: the One Euro filter (Casiez et al.,
// CHI 2012) on each plane parameter. A low-pass whose cut-off rises with the
// signal's speed: on a still projector the cut-off is `minCutoffHz` and the
// tracking noise does not make the picture shimmer; when the projector moves,
// the cut-off rises by `beta` per unit of speed and the picture follows
// within a few frames.
#pragma once

#include <cmath>
#include <numbers>

#include "vision/planar/plane_state.hpp"

namespace keystone::vision {

struct SmoothingConfig {
    bool enabled = true;
    double minCutoffHz = 2.0;
    double betaSlope = 30.0;    // per (slope unit / s)
    double betaDepth = 30.0;    // per (fraction of w / s)
    double derivativeCutoffHz = 2.0;
    // Live, the correction computed from frame k is on the wall while
    // frame k+1 is captured: extrapolating by one frame interval along the
    // filtered velocity keeps the picture from lagging a moving projector.
    // 0 for replay, where each frame's correction is judged against that
    // frame.
    double leadFrames = 0.0;
};

class OneEuro {
public:
    void reset() { initialised_ = false; }

    // The filtered value, extrapolated `lead` seconds along the filtered
    // velocity.
    double filter(double x, double dt, double minCutoff, double beta, double dCutoff, double lead = 0) {
        if (!initialised_ || !(dt > 0)) {
            initialised_ = true;
            x_ = x;
            dx_ = 0;
            return x;
        }
        const double dx = (x - x_) / dt;
        dx_ += alpha(dt, dCutoff) * (dx - dx_);
        const double cutoff = minCutoff + beta * std::abs(dx_);
        x_ += alpha(dt, cutoff) * (x - x_);
        return x_ + lead * dx_;
    }

private:
    static double alpha(double dt, double cutoffHz) {
        const double tau = 1.0 / (2 * std::numbers::pi * cutoffHz);
        return 1.0 / (1.0 + tau / dt);
    }

    bool initialised_ = false;
    double x_ = 0, dx_ = 0;
};

class PlaneSmoother {
public:
    explicit PlaneSmoother(SmoothingConfig config = {}) : config_(config) {}

    void reset() {
        p_.reset();
        q_.reset();
        w_.reset();
    }

    PlaneState filter(const PlaneState& s, double dt) {
        if (!config_.enabled) return s;
        PlaneState out;
        const double lead = config_.leadFrames * dt;
        out.p = p_.filter(s.p, dt, config_.minCutoffHz, config_.betaSlope, config_.derivativeCutoffHz, lead);
        out.q = q_.filter(s.q, dt, config_.minCutoffHz, config_.betaSlope, config_.derivativeCutoffHz, lead);
        // Depth in log units, so the same beta serves near and far walls.
        out.w = std::exp(w_.filter(std::log(s.w), dt, config_.minCutoffHz, config_.betaDepth,
                                   config_.derivativeCutoffHz, lead));
        return out;
    }

private:
    SmoothingConfig config_;
    OneEuro p_, q_, w_;
};

}  // namespace keystone::vision
