// The room around the projection: what hangs on the wall, what passes in
// front of it, and where the wall ends. All off by default.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <opencv2/core.hpp>

namespace keystone::sim {

enum class WallPattern {
    Plain,      // painted plaster (the fractal texture only)
    Brick,      // bare brick: 215 x 65 mm bricks, 10 mm mortar, each brick its own shade
    Wallpaper,  // patterned wallpaper: bold stripes with a diamond motif
};

// A hand and forearm crossing the picture, in a plane parallel to the wall,
// `depth` metres in front of it: lit by the projector (the picture lands on
// it) and casting its shadow onto the wall. Position in the wall frame:
// the hand's centre moves along x from `startX` at `speed` m/s, at height y.
struct Occluder {
    bool enabled = false;
    double depth = 0.5;
    double startX = -1.6, speed = 1.2, y = 0.05;
    double handRadius = 0.08, armWidth = 0.10;  // the arm runs from the hand down out of view
    cv::Vec3f albedo{0.33f, 0.42f, 0.60f};     // skin, BGR

    // Wall-frame (x, y) inside the hand or arm at time t.
    bool covers(double wx, double wy, double t) const {
        const double cx = startX + speed * t;
        const double dx = wx - cx, dy = wy - y;
        return dx * dx + dy * dy < handRadius * handRadius || (std::abs(dx) < 0.5 * armWidth && dy > 0);
    }
};

// The wall ends at x = `x` (wall frame): beyond it the picture falls onto
// another surface `depth` metres further back (a recess, a room behind a
// door), darker, with the step between them in shadow.
struct WallEdge {
    bool enabled = false;
    double x = 0.55;
    double depth = 0.7;
    cv::Vec3f albedo{0.36f, 0.40f, 0.45f};
};

namespace detail {

// Albedo of a patterned wall at wall-frame (x, y), metres; `grain` is the
// fractal texture factor (1 +- a few percent).
cv::Vec3f patternAlbedo(WallPattern pattern, double x, double y, float grain, uint64_t seed);

}  // namespace detail

}  // namespace keystone::sim
