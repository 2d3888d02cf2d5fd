// Temporal smoothing of the correction: the One Euro filter (Casiez et al.,
// CHI 2012) on each plane parameter. A low-pass whose cut-off rises with the
// signal's speed: on a still projector the cut-off is `minCutoffHz` and the
// tracking noise does not make the picture shimmer; when the projector moves,
// the cut-off rises by `beta` per unit of speed and the picture follows
// within a few frames.
//
// Live, the picture computed from a camera frame is on the wall while the
// next frame is captured, so the plane is also predicted over that latency
// (`leadFrames`). During a fast pan the wall's slope changes by ~0.03 a
// frame, which at 25 degrees off-axis is ~1.3% of aspect on the wall, so the
// prediction has to follow the motion from the first frames of a pan. The
// One Euro filter's own derivative (low-passed at 2 Hz for its cut-off)
// trails the start of a pan by about two frames, and its position trails it
// too; while the projector moves, the prediction therefore starts from the
// tracked plane itself and carries it along a faster velocity estimate.
// While it is still, the picture is the smoothed plane, unextrapolated:
// extrapolating the tracking noise would make it shimmer. Which of the two
// applies is decided with hysteresis, so that neither a noise spike on a
// still projector nor a slow stretch of a hand-held sweep flips it.
#pragma once

#include <algorithm>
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
    // frame k+1 is captured: the plane is predicted `leadFrames` camera
    // frame intervals ahead. The interval is the shortest timestamp spacing
    // since the lock, so frames a busy host dropped do not stretch the lead.
    // 0 for replay, where each frame's correction is judged against that
    // frame; then the output is the One Euro filter's alone.
    double leadFrames = 0.0;
    // The prediction's velocity: the tracked plane's frame-to-frame change,
    // low-passed at this cut-off (enough to keep most of the tracking noise
    // out, not so much that it trails the start of a pan).
    double leadVelocityCutoffHz = 5.0;
    // The fraction of that velocity carried over the latency. A hand's
    // motion often turns within a frame (tremor at 8-12 Hz, the end of a
    // pan), so extrapolating all of it overshoots as often as it helps.
    double leadGain = 0.85;
    // Moving or still, by the slope speed (slope units / s, both slopes
    // together). Moving once the prediction's velocity exceeds
    // `leadStartSpeed` on two frames running (on a still projector it is
    // noise of ~0.05 / s that seldom reaches 0.2, and not on two frames
    // running), or once the One Euro filter's slower, cleaner derivative
    // has stayed over half of it for `leadHoldFrames` frames (a slow sweep);
    // still again once that derivative has stayed under `leadStopSpeed` as
    // long.
    double leadStartSpeed = 0.2;
    double leadStopSpeed = 0.05;
    int leadHoldFrames = 6;
};

class OneEuro {
public:
    void reset() { initialised_ = false; }

    double filter(double x, double dt, double minCutoff, double beta, double dCutoff) {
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
        return x_;
    }

    // The filtered derivative that drives the cut-off, per second.
    double velocity() const { return dx_; }

    // Smoothing factor of a first-order low-pass at `cutoffHz` sampled
    // every `dt` seconds.
    static double alpha(double dt, double cutoffHz) {
        const double tau = 1.0 / (2 * std::numbers::pi * cutoffHz);
        return 1.0 / (1.0 + tau / dt);
    }

private:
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
        haveLast_ = false;
        moving_ = false;
        fastFrames_ = sweepFrames_ = calmFrames_ = 0;
        interval_ = 0;
    }

    // `s` is the plane tracked in a frame `dt` seconds after the previous
    // call (0 for the first frame of a lock). Returns the plane to correct
    // for, `leadFrames` camera frame intervals ahead.
    PlaneState filter(const PlaneState& s, double dt) {
        if (!config_.enabled) return s;
        const double logW = std::log(s.w);
        PlaneState out;
        out.p = p_.filter(s.p, dt, config_.minCutoffHz, config_.betaSlope, config_.derivativeCutoffHz);
        out.q = q_.filter(s.q, dt, config_.minCutoffHz, config_.betaSlope, config_.derivativeCutoffHz);
        // Depth in log units, so the same beta serves near and far walls.
        double outLogW = w_.filter(logW, dt, config_.minCutoffHz, config_.betaDepth, config_.derivativeCutoffHz);
        if (config_.leadFrames > 0) {
            if (haveLast_ && dt > 0) {
                const double a = OneEuro::alpha(dt, config_.leadVelocityCutoffHz);
                vp_ += a * ((s.p - last_.p) / dt - vp_);
                vq_ += a * ((s.q - last_.q) / dt - vq_);
                vw_ += a * ((logW - lastLogW_) / dt - vw_);
                interval_ = interval_ > 0 ? std::min(interval_, dt) : dt;
            } else {
                vp_ = vq_ = vw_ = 0;
            }
            haveLast_ = true;
            last_ = s;
            lastLogW_ = logW;

            const double slow = std::hypot(p_.velocity(), q_.velocity());
            fastFrames_ = std::hypot(vp_, vq_) > config_.leadStartSpeed ? fastFrames_ + 1 : 0;
            sweepFrames_ = slow > config_.leadStartSpeed / 2 ? sweepFrames_ + 1 : 0;
            calmFrames_ = slow < config_.leadStopSpeed ? calmFrames_ + 1 : 0;
            if (fastFrames_ >= 2 || sweepFrames_ >= config_.leadHoldFrames) moving_ = true;
            else if (calmFrames_ >= config_.leadHoldFrames) moving_ = false;
            if (moving_) {
                // The tracked plane itself, carried over the latency.
                const double lead = config_.leadGain * config_.leadFrames * interval_;
                out.p = s.p + lead * vp_;
                out.q = s.q + lead * vq_;
                outLogW = logW + lead * vw_;
            }
        }
        out.w = std::exp(outLogW);
        return out;
    }

private:
    SmoothingConfig config_;
    OneEuro p_, q_, w_;
    // The prediction's state.
    bool haveLast_ = false;
    PlaneState last_;  // the last frame's tracked plane
    double lastLogW_ = 0;
    double vp_ = 0, vq_ = 0, vw_ = 0;  // per second; w in log units
    double interval_ = 0;              // camera frame interval, seconds
    bool moving_ = false;
    int fastFrames_ = 0, sweepFrames_ = 0, calmFrames_ = 0;
};

}  // namespace keystone::vision
