// The wall's appearance, internal to the simulator: linear albedo at a point
// of the wall, given in the wall frame's (x, y) coordinates, metres.
#pragma once

#include <cmath>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "sim/rig.hpp"

namespace keystone::sim::detail {

// Where the fixtures hang, wall frame, metres (x right, y down). The
// projected picture at 2 m is about 1.7 m x 1 m around the point the rig aims
// at, so both fixtures come into view, and partly under the projection, as
// the trajectories sweep.
struct WallLayout {
    // Picture frame: outer rectangle and the width of the dark moulding.
    double frameLeft = -1.15, frameRight = -0.50, frameTop = -0.62, frameBottom = -0.16;
    double frameWidth = 0.045;
    // Door: a dark casing starting at doorX, then the lighter door leaf.
    double doorX = 0.78;
    double casingWidth = 0.07;
};

class WallAppearance {
public:
    explicit WallAppearance(const WallLook& look);

    // Linear BGR albedo of the wall at (x, y). The paint and fixtures are laid
    // out on the nominal plane's coordinates; on a curved surface they follow
    // the surface's (x, y), which is all the simulation needs.
    cv::Vec3f albedo(double x, double y) const {
        const float grain = 1.0f + contrast_ * texture(x, y);
        if (look_.greenPoster && x >= look_.posterRect[0] && y >= look_.posterRect[1] && x <= look_.posterRect[2] &&
            y <= look_.posterRect[3])
            return look_.posterAlbedo * grain;
        if (look_.doorEdge && x >= layout_.doorX) {
            if (x < layout_.doorX + layout_.casingWidth) return casing_ * grain;
            return door_ * grain;
        }
        if (look_.pictureFrame && x >= layout_.frameLeft && x <= layout_.frameRight && y >= layout_.frameTop &&
            y <= layout_.frameBottom) {
            const double w = layout_.frameWidth;
            const bool inside = x > layout_.frameLeft + w && x < layout_.frameRight - w && y > layout_.frameTop + w &&
                                y < layout_.frameBottom - w;
            if (!inside) return frame_ * grain;
            // The picture: a muted two-tone print, sky over ground, split by a
            // gently slanted horizon so it is no second straight edge parallel
            // to the frame.
            const double horizon = layout_.frameTop + 0.55 * (layout_.frameBottom - layout_.frameTop) +
                                   0.08 * (x - layout_.frameLeft);
            return (y < horizon ? sky_ : ground_) * grain;
        }
        if (look_.pattern != WallPattern::Plain)
            return patternAlbedo(look_.pattern, x, y, grain, look_.seed) * look_.wallAlbedoScale;
        return paint_ * grain;
    }

private:
    // Zero-mean, unit-deviation fractal texture, periodic, bilinear.
    float texture(double x, double y) const {
        const double u = x * kTexelsPerMetre, v = y * kTexelsPerMetre;
        const double fu = std::floor(u), fv = std::floor(v);
        const float a = static_cast<float>(u - fu), b = static_cast<float>(v - fv);
        const int mask = kTextureSize - 1;
        const int i0 = static_cast<int>(static_cast<int64_t>(fu) & mask), j0 = static_cast<int>(static_cast<int64_t>(fv) & mask);
        const int i1 = (i0 + 1) & mask, j1 = (j0 + 1) & mask;
        const float* r0 = &texture_[static_cast<size_t>(j0) * kTextureSize];
        const float* r1 = &texture_[static_cast<size_t>(j1) * kTextureSize];
        return (1 - b) * ((1 - a) * r0[i0] + a * r0[i1]) + b * ((1 - a) * r1[i0] + a * r1[i1]);
    }

    static constexpr int kTextureSize = 512;           // power of two: wrap by mask
    static constexpr double kTexelsPerMetre = 200.0;  // 5 mm texels, a 2.56 m tile

    WallLook look_;
    WallLayout layout_;
    float contrast_;
    cv::Vec3f paint_, casing_, door_, frame_, sky_, ground_;
    std::vector<float> texture_;
};

}  // namespace keystone::sim::detail
