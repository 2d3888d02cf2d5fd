// Deterministic random numbers for the simulator, internal. The standard
// distributions (std::normal_distribution and friends) are free to differ
// between library implementations; these conversions are spelled out, so a
// seed gives the same scene on every platform built from the same source.
#pragma once

#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>

namespace keystone::sim::detail {

// SplitMix64 finaliser: decorrelates nearby seeds (frame i and i + 1) before
// they seed a Mersenne twister.
inline uint64_t mixSeed(uint64_t x) {
    x += 0x9e3779b97f4a7c15ULL;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
}

class Random {
public:
    explicit Random(uint64_t seed) : engine_(mixSeed(seed)) {}

    // Uniform in (0, 1]: 53 random bits, never 0 (Box-Muller takes a log).
    double uniform() { return (static_cast<double>(engine_() >> 11) + 1.0) * 0x1.0p-53; }
    double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

    // Standard normal by Box-Muller; the second value of each pair is kept.
    double gaussian() {
        if (hasSpare_) {
            hasSpare_ = false;
            return spare_;
        }
        const double r = std::sqrt(-2.0 * std::log(uniform()));
        const double phi = 2.0 * std::numbers::pi * uniform();
        spare_ = r * std::sin(phi);
        hasSpare_ = true;
        return r * std::cos(phi);
    }

private:
    std::mt19937_64 engine_;
    double spare_ = 0;
    bool hasSpare_ = false;
};

// Fast standard normal samples for sensor noise: each 64-bit draw gives four
// 16-bit indices into a table of the normal quantiles at (i + 0.5) / 65536.
// The samples are the normal distribution quantised to 65536 levels and cut
// at +-4.3 sigma, indistinguishable after 8-bit rounding, and about ten
// times cheaper than Box-Muller's log and trigonometry per sample.
class GaussianNoise {
public:
    explicit GaussianNoise(uint64_t seed) : engine_(mixSeed(seed)) {}

    float next() {
        if (left_ == 0) {
            bits_ = engine_();
            left_ = 4;
        }
        const auto index = static_cast<uint16_t>(bits_);
        bits_ >>= 16;
        --left_;
        return table()[index];
    }

private:
    static const float* table();

    std::mt19937_64 engine_;
    uint64_t bits_ = 0;
    int left_ = 0;
};

}  // namespace keystone::sim::detail
