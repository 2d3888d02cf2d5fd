// The projected checkerboard of the non-planar surface correction: the
// pattern the projector shows, and the detector that finds its inner corners
// in a camera image and labels each with its (column, row). Pure, no I/O.
//
// The detector follows Sun et al.'s ring test (a corner of a checkerboard is
// a pixel around which the rings of a small window change between dark and
// bright exactly four times, the opposite sectors alike), behind a cheap
// first pass so the ring test runs only where it can succeed; candidates are
// clustered, refined to sub-pixel precision and connected by a Delaunay
// triangulation whose edges are filtered to the board's quad grid, which is
// then labelled by growing from its most regular quad.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace keystone::vision::surface {

struct CheckerboardPattern {
    cv::Mat image;                     // CV_8UC3 BGR projector image (white squares 255, black 0), projector size
    cv::Size inner;                    // inner corners, cols x rows
    std::vector<cv::Point2d> corners;  // projector px (pixel centres at integers), row-major from the top-left inner corner
    double squarePx = 0;               // side of one square, projector px
    cv::Rect2d board;                  // the board's outer edges (squares only), projector px
};

// A checkerboard with inner.width x inner.height inner corners filling the projector image
// less a margin of `margin` (fraction of each side) lit white, squares as square as the size allows.
CheckerboardPattern makeCheckerboardPattern(cv::Size projector, cv::Size inner, double margin = 0.08);

struct CheckerboardDetection {
    bool found = false;
    std::vector<cv::Point2d> corners;  // camera px, row-major from the top-left inner corner as the camera sees it
    std::string reason;                // why not found, for messages
    // Diagnostics (filled whether found or not): every refined corner
    // candidate, and the grid edges kept after filtering (index pairs into
    // `candidates`).
    std::vector<cv::Point2d> candidates;
    std::vector<std::pair<int, int>> edges;
};

struct CheckerboardOptions {
    // Ring test: radii of the rings around a candidate pixel, camera px.
    // Three radii (min, between, max), two of which must pass: the test holds
    // for squares from ~8 px and for corners blurred by several px.
    int minRadius = 3;
    int maxRadius = 8;
    // Smallest contrast (grey levels) between the bright and dark sectors of
    // a corner's rings; below it the ring is noise.
    double minContrast = 5;
    // Sub-pixel refinement: half-size of the window, px, at most 31 (0: from
    // the local square size s, the shortest edge to a neighbour: half of s
    // up to 9 px, a third of s beyond, 2 to 12 px. A defocused corner on
    // small squares needs the edges' gradients out to half a square (a
    // third let blur and noise move a curtain's corners 0.48 px RMS); on
    // large squares in photographs a window that wide takes in the lens's
    // curved edges, so it grows no further than before).
    int refineHalfWindow = 0;
    // Edges longer than this factor times the local median are cut.
    double maxEdgeRatio = 1.6;
};

CheckerboardDetection detectCheckerboard(const cv::Mat& image /* BGR8 or GRAY8 */, cv::Size inner,
                                         const CheckerboardOptions& options = {});

}  // namespace keystone::vision::surface
