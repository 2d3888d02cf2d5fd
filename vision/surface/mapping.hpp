// The camera <-> projector mapping of one projector on a non-planar surface
// (seed 001, section 3.3): R (camera px -> projector px) and R^-1 (projector
// px -> camera px) as rational Bezier maps fitted to the checkerboard's
// corner correspondences, with the fit's residuals in both pixel spaces.
#pragma once

#include <Eigen/Core>
#include <opencv2/core/types.hpp>
#include <vector>

#include "vision/surface/bezier.hpp"

namespace keystone::vision::surface {

struct SurfaceMapping {
    RationalBezierMap projFromCam;  // R
    RationalBezierMap camFromProj;  // R^-1
    cv::Size inner;                 // the corner grid, columns x rows
    std::vector<Eigen::Vector2d> projectorCorners, cameraCorners;  // row-major
    double rmsCameraPx = 0, maxCameraPx = 0;        // R^-1 at the corners
    double rmsProjectorPx = 0, maxProjectorPx = 0;  // R at the corners
    int cellsCamFromProj = 1, cellsProjFromCam = 1; // patches per side
};

// Fits both maps. `projector` and `camera` are the grid's inner corners,
// row-major, `inner` columns x rows of them. Throws std::invalid_argument on
// sizes that do not match the grid or a grid smaller than 2x2.
SurfaceMapping fitSurfaceMapping(const std::vector<Eigen::Vector2d>& projector,
                                 const std::vector<Eigen::Vector2d>& camera, cv::Size inner,
                                 const BezierFitOptions& options = {});

// The outline of the corner grid as the camera sees it: R^-1 along the
// grid's outer boundary in projector pixels (straight between the outer
// corners there), sampled every `stepPx` projector pixels, clockwise on the
// screen. `extendPx` pushes the boundary out by that many projector pixels
// (R^-1 extrapolates there).
std::vector<Eigen::Vector2d> cameraOutline(const SurfaceMapping& mapping, double stepPx = 4, double extendPx = 0);

}  // namespace keystone::vision::surface
