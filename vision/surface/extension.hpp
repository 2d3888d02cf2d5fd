// How far beyond the checkerboard's corner grid the mapping may be trusted,
// so that the display rectangle and the map can use the projector's margin
// around the board. Bezier patches extrapolate smoothly but without data;
// how well is measured, not assumed: the mapping is fitted again to the grid
// without its outer ring of corners (the control points, with the full
// fit's denominator: the perspective is global, the shape is what
// extrapolates) and asked where that ring lands, one square beyond its own
// outer corners. When every ring corner lands within the map's own gates of
// where the camera saw it, the full fit (which has the ring as well) is
// taken to hold one square beyond its outer corners, up to the projector
// image's edge.
#pragma once

#include <opencv2/core/types.hpp>
#include <string>

#include "vision/surface/mapping.hpp"

namespace keystone::vision::surface {

struct GridExtension {
    double px = 0;  // projector px beyond the outer corners, each way; 0: none
    // The held-out ring against where the camera saw it (camera px).
    double ringRmsPx = 0, ringMaxPx = 0;
    std::string reason;  // why not extended (empty when px > 0)
};

struct GridExtensionOptions {
    double maxRingRmsPx = 0.5, maxRingMaxPx = 1.0;  // the map's gates
};

// `projector`: the projector image size (the extension stops at its edge).
// Grids under 6x6 corners are not extended (the inner fit needs 4x4).
GridExtension gridExtension(const SurfaceMapping& mapping, cv::Size projector, const BezierFitOptions& fit = {},
                            const GridExtensionOptions& options = {});

}  // namespace keystone::vision::surface
