// W = R * S as the renderer's map (seed 001, section 3.5): for every
// projector pixel p, the content pixel that must be shown there so that the
// camera sees the content filling the target rectangle,
//   W(p) = S^-1(R^-1(p)),
// R^-1 the projector -> camera mapping and S the similarity onto the target
// rectangle; negative where R^-1(p) falls outside the rectangle (nothing is
// shown) or p lies outside the part of the projector the fit is valid for.
#pragma once

#include <functional>
#include <opencv2/core.hpp>
#include <string>

#include "vision/surface/display_area.hpp"
#include "vision/surface/mapping.hpp"

namespace keystone::vision::surface {

struct WarpMap {
    cv::Mat mapX, mapY;   // CV_32FC1, projector size
    cv::Rect2d targetRect;  // camera px
    cv::Size content;
    // Several projectors: this one's blend mask (CV_32FC1, projector size,
    // values in [0, 1]; blend.hpp); empty with one projector.
    cv::Mat blend;
};

// `extendPx`: how far beyond the corner grid (projector px) the map may
// show content; 0 keeps to the grid.
WarpMap makeWarpMap(const SurfaceMapping& mapping, const cv::Rect2d& targetRect, cv::Size content,
                    cv::Size projector, double extendPx = 0);

// MAP.yml of CONVENTIONS.md (map_x, map_y, target_rect) plus the fit's
// figures and, where there is one, `blend_mask`, as FileStorage YAML text
// (the caller stores it atomically); `extra` writes more keys after them
// (what the map was made from), which parseWarpMap ignores.
std::string serializeWarpMap(const WarpMap& map, double rmsCameraPx, double rmsProjectorPx,
                             const std::function<void(cv::FileStorage&)>& extra = {});
// Parses it back; throws std::runtime_error naming `origin` and the key on a
// missing key, a wrong type or size, or non-finite numbers.
WarpMap parseWarpMap(const std::string& yaml, const std::string& origin);

}  // namespace keystone::vision::surface
