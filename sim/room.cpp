#include "sim/room.hpp"

#include <cmath>

#include "sim/random.hpp"

namespace keystone::sim::detail {

namespace {

// A stable shade per brick: 0.7 .. 1.3 from the brick's row and column.
float brickShade(int64_t row, int64_t col, uint64_t seed) {
    const uint64_t h = mixSeed(seed ^ (static_cast<uint64_t>(row) * 0x9e3779b97f4a7c15ULL) ^
                               (static_cast<uint64_t>(col) * 0xc2b2ae3d27d4eb4fULL));
    return 0.7f + 0.6f * static_cast<float>(h >> 40) / static_cast<float>(1ULL << 24);
}

}  // namespace

cv::Vec3f patternAlbedo(WallPattern pattern, double x, double y, float grain, uint64_t seed) {
    if (pattern == WallPattern::Brick) {
        constexpr double kCourse = 0.075, kLength = 0.225, kMortar = 0.010;
        const double r = std::floor(y / kCourse);
        const auto row = static_cast<int64_t>(r);
        const double shifted = x + ((row & 1) ? 0.5 * kLength : 0.0);
        const double c = std::floor(shifted / kLength);
        const double u = shifted - c * kLength, v = y - r * kCourse;
        if (u < kMortar || v < kMortar) return cv::Vec3f(0.52f, 0.55f, 0.58f) * grain;  // mortar, light grey
        const float s = brickShade(row, static_cast<int64_t>(c), seed);
        return cv::Vec3f(0.13f, 0.20f, 0.42f) * (s * grain);  // red-brown brick (BGR)
    }
    if (pattern == WallPattern::Wallpaper) {
        // 12 cm vertical stripes, alternately cream and dusty blue, with a
        // dark diamond lattice over them.
        const double stripe = std::floor(x / 0.06);
        const bool alt = static_cast<int64_t>(stripe) % 2 != 0;
        cv::Vec3f base = alt ? cv::Vec3f(0.55f, 0.42f, 0.30f) : cv::Vec3f(0.62f, 0.72f, 0.78f);
        const double a = std::fmod(std::abs(x + y), 0.16), b = std::fmod(std::abs(x - y), 0.16);
        if (a < 0.012 || b < 0.012) base = cv::Vec3f(0.12f, 0.10f, 0.16f);
        return base * grain;
    }
    return cv::Vec3f(0.75f, 0.74f, 0.72f) * grain;
}

}  // namespace keystone::sim::detail
