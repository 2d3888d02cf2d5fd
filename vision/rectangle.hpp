// The largest upright rectangle of the content's aspect inside the projected
// area on the wall, and the pre-warp that puts the content there.
#pragma once

#include <Eigen/Core>
#include <optional>

#include "vision/camera.hpp"
#include "vision/region.hpp"

namespace keystone::vision {

// A frame on the plane: origin, and unit axes `right` (the camera's x axis
// projected onto the plane, i.e. the wall's horizontal as the camera sees it)
// and `down` = n x right. Plane coordinates (u, v) <-> X = origin + u right + v down.
struct PlaneFrame {
    Eigen::Vector3d origin;
    Eigen::Vector3d right;
    Eigen::Vector3d down;

    static PlaneFrame upright(const Plane& plane);
    Eigen::Vector2d toPlane(const Eigen::Vector3d& X) const;
    Eigen::Vector3d toCamera(const Eigen::Vector2d& uv) const { return origin + uv.x() * right + uv.y() * down; }
};

// Largest axis-aligned rectangle of width/height = aspect inside a convex
// quadrilateral (any winding), in the quad's 2D coordinates. Solved exactly
// as a 3-variable linear programme (centre, height). Returns corners TL TR BR
// BL (u right, v down), or nullopt for a degenerate or non-convex quad.
std::optional<Quad2> largestInscribedRectangle(const Quad2& quad, double aspect);

struct Correction {
    Eigen::Matrix3d prewarp;  // content pixels -> projector pixels
    Quad3 wallRect;           // the content rectangle on the wall, camera frame, TL TR BR BL
    Quad2 projRect;           // the same in projector pixels
    double area = 0;          // of wallRect, square metres
};

// The correction for a plane: the projector area usable for content is the
// projector image minus `marginPx` on each side (the green frame); its four
// corners are cast onto the plane, the largest upright rectangle of
// contentWidth:contentHeight is found there, and the pre-warp maps the
// content's outer corners (-0.5, -0.5) ... (W-0.5, H-0.5) to that
// rectangle's corners in projector pixels. nullopt when a projector ray
// misses the plane.
std::optional<Correction> computeCorrection(const ProCamPair& pair, const Plane& plane, int contentWidth,
                                            int contentHeight, double marginPx);

}  // namespace keystone::vision
