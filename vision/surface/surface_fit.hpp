// The whole non-planar calibration from corner correspondences: the
// mappings, the display rectangle over the union of the projectors'
// coverages, each projector's map W = R * S, and the blend masks where
// there are several. Shared by `keystone-tool fit-surface` and the daemon's
// `calibrate surface`.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "vision/surface/extension.hpp"
#include "vision/surface/mapping.hpp"
#include "vision/surface/warp_map.hpp"

namespace keystone::vision::surface {

struct ProjectorCorners {
    cv::Size projector;                 // projector image size
    std::vector<cv::Point2d> projected; // the pattern's inner corners, projector px, row-major
    std::vector<cv::Point2d> seen;      // the same corners in the camera image, camera px
};

struct SurfaceFitOptions {
    BezierFitOptions bezier;
    // A fit whose RMS at the corners exceeds this (camera px) is refused:
    // a mislabelled corner or a surface the patches cannot follow.
    double maxRmsCameraPx = 1.0;
    double cellPx = 0.5;  // display-area search resolution, camera px
    // One projector: let the rectangle and the map reach beyond the corner
    // grid as far as the fit is shown to extrapolate (extension.hpp).
    bool extendBeyondGrid = false;
};

struct SurfaceFit {
    bool ok = false;
    std::string reason;  // why not ok
    std::vector<SurfaceMapping> mappings;
    std::vector<WarpMap> maps;     // per projector
    std::vector<cv::Mat> blend;    // per projector; empty with one projector
    cv::Rect2d targetRect;
    std::vector<GridExtension> extensions;  // per projector, with extendBeyondGrid
};

SurfaceFit fitSurface(const std::vector<ProjectorCorners>& projectors, cv::Size inner, cv::Size content,
                      cv::Size camera, const SurfaceFitOptions& options = {});

// The capture with what the fit found drawn over it: corners (yellow), the
// mesh of R^-1 along the grid's lines (blue), each coverage outline (green)
// and the target rectangle (red).
cv::Mat drawSurfaceFit(const cv::Mat& capture, const SurfaceFit& fit);

}  // namespace keystone::vision::surface
