// The valid display area (seed 001, section 3.4): the largest axis-aligned
// rectangle of the content's aspect inside what the projectors cover as the
// camera sees it, and the similarity S from content pixels onto it.
//
// The seed grows a rectangle from the coverage's centroid until a corner
// touches the boundary, which misses the best one wherever the coverage is
// not symmetric about its centroid. Here the search is exact on a grid:
// scaling y by the aspect a = w / h turns every rectangle of that aspect
// into a square, and the largest square of set cells in a binary mask is a
// one-pass dynamic programme (side(i, j) = 1 + min of the three neighbours
// above and to the left). The mask is the coverage rasterised at `cellPx`
// and eroded by one cell, so every set cell lies wholly inside. Any square
// of side L inside the coverage contains a grid-aligned square of set cells
// of side L - 3 cellPx (one cell for the alignment, two for the erosion),
// so the result's width is within 3 cellPx of the true optimum's: with the
// default 0.5 px, within 1.5 camera px, well under 1% in area for a
// rectangle a few hundred pixels wide.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

namespace keystone::vision::surface {

// Largest rectangle of aspect w / h = `aspect` inside the union of the
// polygons (camera px, pixel-centre convention, any orientation, need not be
// convex). Returns an empty rectangle when there is none.
cv::Rect2d largestAspectRect(const std::vector<std::vector<Eigen::Vector2d>>& polygons, double aspect,
                             double cellPx = 0.5);

// The similarity S: content pixel -> camera pixel, filling `rect` with a
// content of `content` size (pixel-centre convention: the content's span
// [-0.5, W - 0.5] onto [x, x + w]).
struct Similarity {
    double scale = 1;          // camera px per content px
    Eigen::Vector2d offset{0, 0};  // camera position of content (-0.5, -0.5)

    static Similarity fill(const cv::Rect2d& rect, cv::Size content);
    Eigen::Vector2d toCamera(const Eigen::Vector2d& content) const {
        return offset + scale * (content + Eigen::Vector2d(0.5, 0.5));
    }
    Eigen::Vector2d toContent(const Eigen::Vector2d& camera) const {
        return (camera - offset) / scale - Eigen::Vector2d(0.5, 0.5);
    }
};

}  // namespace keystone::vision::surface
