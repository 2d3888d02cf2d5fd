// The correction's temporal smoothing and its prediction over the display
// latency, on synthetic plane tracks at 30 frames a second with the tracking
// noise of the 320x240 rig (slopes +-0.0015 and +-0.004, depth +-0.05%).
// The truth is known exactly, so each property is measured against it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <random>
#include <vector>

#include "vision/planar/smoothing.hpp"

namespace kv = keystone::vision;

namespace {

constexpr double kFrame = 1.0 / 30;

struct Sample {
    double t;
    kv::PlaneState truth;
};

// The smoother's output for `track` with the tracking noise added (scaled by
// `noise`), seeded.
std::vector<kv::PlaneState> smooth(const kv::SmoothingConfig& config, const std::vector<Sample>& track,
                                   double noise = 1.0, unsigned seed = 7) {
    kv::PlaneSmoother smoother(config);
    std::mt19937 rng(seed);
    std::normal_distribution<double> p(0, 0.0015 * noise), q(0, 0.004 * noise), w(0, 0.0005 * noise);
    std::vector<kv::PlaneState> out;
    for (size_t i = 0; i < track.size(); ++i) {
        kv::PlaneState s = track[i].truth;
        s.p += p(rng);
        s.q += q(rng);
        s.w *= std::exp(w(rng));
        out.push_back(smoother.filter(s, i == 0 ? 0 : track[i].t - track[i - 1].t));
    }
    return out;
}

// `frames` frames of `at(t)`, one every camera frame interval.
std::vector<Sample> sampled(int frames, const std::function<kv::PlaneState(double)>& at) {
    std::vector<Sample> track;
    for (int i = 0; i < frames; ++i) track.push_back({i * kFrame, at(i * kFrame)});
    return track;
}

kv::SmoothingConfig live() {
    kv::SmoothingConfig c;
    c.leadFrames = 1.0;
    return c;
}

// RMS frame-to-frame change of the slopes from frame `from` on: what a
// still projector's picture shows as shimmer.
double slopeJitter(const std::vector<kv::PlaneState>& s, size_t from) {
    double sum = 0;
    size_t n = 0;
    for (size_t i = from + 1; i < s.size(); ++i, ++n)
        sum += std::pow(s[i].p - s[i - 1].p, 2) + std::pow(s[i].q - s[i - 1].q, 2);
    return std::sqrt(sum / static_cast<double>(n));
}

// A pan shaped as the hand-held scenario's: the slope p moves by `amount`
// with a raised-cosine speed profile over `seconds`, starting at `start`.
double pan(double t, double start, double seconds, double amount) {
    const double u = std::clamp((t - start) / seconds, 0.0, 1.0);
    return amount * (0.5 - 0.5 * std::cos(std::numbers::pi * u));
}

}  // namespace

TEST(Smoothing, ReplayIsTheOneEuroFilterAlone) {
    // leadFrames = 0 (replay, the tracker gates): each parameter is the One
    // Euro filter's output, nothing predicted.
    const auto track = sampled(60, [](double t) { return kv::PlaneState{-0.3 + 0.4 * t, 0.05 - 0.1 * t, 2.0 + t}; });
    const kv::SmoothingConfig config;
    const auto out = smooth(config, track);
    kv::OneEuro p, q, w;
    std::mt19937 rng(7);
    std::normal_distribution<double> np(0, 0.0015), nq(0, 0.004), nw(0, 0.0005);
    for (size_t i = 0; i < track.size(); ++i) {
        const double dt = i == 0 ? 0 : kFrame;
        const double ep = np(rng), eq = nq(rng), ew = nw(rng);
        const kv::PlaneState& s = track[i].truth;
        EXPECT_NEAR(out[i].p, p.filter(s.p + ep, dt, config.minCutoffHz, config.betaSlope, config.derivativeCutoffHz),
                    1e-15);
        EXPECT_NEAR(out[i].q, q.filter(s.q + eq, dt, config.minCutoffHz, config.betaSlope, config.derivativeCutoffHz),
                    1e-15);
        EXPECT_NEAR(out[i].w, std::exp(w.filter(std::log(s.w) + ew, dt, config.minCutoffHz, config.betaDepth,
                                                config.derivativeCutoffHz)),
                    1e-12);
    }
}

TEST(Smoothing, StillProjectorDoesNotShimmer) {
    // A still projector: the prediction must neither extrapolate the
    // tracking noise nor let it through. Its picture moves no more than
    // the smoothed plane's alone (within 10%), and far less than the
    // tracked plane.
    const auto track = sampled(400, [](double) { return kv::PlaneState{-0.3, 0.05, 2.0}; });
    const double raw = std::hypot(0.0015, 0.004) * std::sqrt(2.0);
    for (unsigned seed : {1u, 2u, 3u}) {
        const double replay = slopeJitter(smooth(kv::SmoothingConfig{}, track, 1.0, seed), 30);
        const double withLead = slopeJitter(smooth(live(), track, 1.0, seed), 30);
        std::printf("[ figures  ] still, seed %u: slope jitter per frame %.5f tracked, %.5f smoothed, %.5f live\n",
                    seed, raw, replay, withLead);
        EXPECT_LT(withLead, 1.1 * replay) << "seed " << seed;
        EXPECT_LT(withLead, 0.5 * raw) << "seed " << seed;
    }
}

TEST(Smoothing, PredictsAPanOverTheLatency) {
    // Pans of 0.25-0.4 in slope over 0.45-0.6 s (15-20 degrees, at up to 75
    // deg/s: brisker than the hand-held scenario's), on a slow sweep either
    // way or from rest. Live, the output for frame k is judged against the
    // plane at frame k+1. Over the pan its RMS error must stay under half
    // the frame-to-frame motion, which is what showing the tracked plane of
    // frame k would cost; from rest the first two frames of the pan are not
    // yet known to be motion, so a little more is allowed.
    struct Case {
        double sweep, amount, seconds, limit;
    };
    for (const Case& c : {Case{-0.15, -0.4, 0.45, 0.5}, Case{-0.15, 0.25, 0.6, 0.5}, Case{0.15, 0.25, 0.6, 0.5},
                          Case{0.15, -0.4, 0.45, 0.5}, Case{0.0, -0.4, 0.45, 0.55}}) {
        const double start = 1.0;
        const auto at = [&](double t) { return -0.1 + c.sweep * t + pan(t, start, c.seconds, c.amount); };
        const auto track = sampled(75, [&](double t) { return kv::PlaneState{at(t), 0.05, 2.0}; });
        const auto out = smooth(live(), track);
        double error = 0, motion = 0;
        for (size_t k = 0; k + 1 < track.size(); ++k) {
            if (track[k].t < start || track[k].t >= start + c.seconds) continue;
            error += std::pow(out[k].p - at(track[k + 1].t), 2);
            motion += std::pow(at(track[k + 1].t) - at(track[k].t), 2);
        }
        const double ratio = std::sqrt(error / motion);
        std::printf("[ figures  ] pan %+.2f over %.2f s on a sweep of %+.2f / s: RMS error at display %.2f of "
                    "the motion\n",
                    c.amount, c.seconds, c.sweep, ratio);
        EXPECT_LT(ratio, c.limit) << "sweep " << c.sweep << ", pan " << c.amount;
    }
}

TEST(Smoothing, DroppedFrameDoesNotStretchTheLead) {
    // A steady pan (slope -0.6 / s, 0.02 a frame) with frame 40 dropped by
    // a busy host: the picture computed from frame 41 is shown one camera
    // frame interval later, not the two that passed since frame 39.
    const double v = -0.6;
    std::vector<Sample> track;
    for (int i = 0; i < 60; ++i)
        if (i != 40) track.push_back({i * kFrame, kv::PlaneState{-0.1 + v * i * kFrame, 0.05, 2.0}});
    const auto out = smooth(live(), track, 0.0);
    const double step = std::abs(v) * kFrame;
    for (size_t k = 30; k < track.size(); ++k) {
        const double next = -0.1 + v * (track[k].t + kFrame);
        EXPECT_LT(std::abs(out[k].p - next), 0.25 * step) << "frame at t = " << track[k].t;
    }
}
