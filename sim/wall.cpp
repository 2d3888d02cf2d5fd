#include "sim/wall.hpp"

#include <algorithm>
#include <opencv2/core.hpp>

#include "sim/random.hpp"

namespace keystone::sim::detail {

namespace {

cv::Vec3f toVec3f(const cv::Vec3d& v) {
    return {static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2])};
}

// Periodic fractal noise: white noise shaped in the frequency domain to an
// amplitude spectrum ~ 1 / f (pink, like plaster or a roller finish), with the
// wavelengths above ~1 m rolled off so the wall has no large blotches. Being
// built by a DFT it tiles seamlessly, which the mask-wrapped lookup relies on.
std::vector<float> fractalTexture(int size, uint64_t seed) {
    GaussianNoise random(seed);
    cv::Mat noise(size, size, CV_32F);
    for (int y = 0; y < size; ++y) {
        auto* row = noise.ptr<float>(y);
        for (int x = 0; x < size; ++x) row[x] = random.next();
    }
    cv::Mat spectrum;
    cv::dft(noise, spectrum, cv::DFT_COMPLEX_OUTPUT);
    const double rollOff = 2.5;  // cycles per tile: a ~1 m wavelength
    for (int y = 0; y < size; ++y) {
        auto* row = spectrum.ptr<cv::Vec2f>(y);
        const double fy = std::min(y, size - y);
        for (int x = 0; x < size; ++x) {
            const double fx = std::min(x, size - x);
            const double f2 = fx * fx + fy * fy;
            const double gain = f2 == 0 ? 0.0 : std::sqrt(f2) / (f2 + rollOff * rollOff);
            row[x] *= static_cast<float>(gain);
        }
    }
    cv::Mat texture;
    cv::idft(spectrum, texture, cv::DFT_REAL_OUTPUT | cv::DFT_SCALE);
    cv::Scalar mean, stddev;
    cv::meanStdDev(texture, mean, stddev);
    std::vector<float> out(static_cast<size_t>(size) * static_cast<size_t>(size));
    const double scale = stddev[0] > 0 ? 1.0 / stddev[0] : 0.0;
    for (int y = 0; y < size; ++y) {
        const auto* row = texture.ptr<float>(y);
        for (int x = 0; x < size; ++x)
            out[static_cast<size_t>(y) * static_cast<size_t>(size) + static_cast<size_t>(x)] =
                static_cast<float>(std::clamp((row[x] - mean[0]) * scale, -3.0, 3.0));
    }
    return out;
}

}  // namespace

WallAppearance::WallAppearance(const WallLook& look)
    : look_(look), contrast_(static_cast<float>(look.textureContrast)) {
    // wallAlbedoScale darkens the whole wall, fixtures included, so a dark
    // calibration background stays dark around the card too.
    const auto s = static_cast<float>(look.wallAlbedoScale);
    paint_ = toVec3f(look.base) * s;
    casing_ = cv::Vec3f(0.16f, 0.17f, 0.19f) * s;  // painted door casing, dark grey
    door_ = cv::Vec3f(0.30f, 0.42f, 0.55f) * s;    // wooden door leaf (BGR: warm brown)
    frame_ = cv::Vec3f(0.05f, 0.06f, 0.08f) * s;   // dark moulding
    sky_ = cv::Vec3f(0.55f, 0.45f, 0.35f) * s;     // muted blue
    ground_ = cv::Vec3f(0.22f, 0.38f, 0.30f) * s;  // muted olive
    texture_ = fractalTexture(kTextureSize, look.seed);
}

}  // namespace keystone::sim::detail
