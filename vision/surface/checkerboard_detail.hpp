// The stages of the checkerboard detector, internal to vision/surface.
#pragma once

#include <opencv2/core.hpp>
#include <utility>
#include <vector>

#include "vision/surface/checkerboard.hpp"

namespace keystone::vision::surface::detail {

// A corner candidate: position (camera px) and the contrast between its
// bright and dark sectors (grey levels).
struct Candidate {
    cv::Point2d p;
    double contrast = 0;
};

// The first pass and the ring test, merged by clustering: integer-precision
// corner candidates. `smooth` is the lightly smoothed grey image (CV_8U);
// only the strongest seeds, 6 x `expected` (the board's corner
// count), get the ring test.
std::vector<Candidate> findCandidates(const cv::Mat& smooth, const CheckerboardOptions& options, int expected);

// Sun et al.'s ring test at pixel (x, y): the rings of radius r show four
// dark/bright transitions, opposite sectors alike. Returns the contrast
// (mean bright - mean dark over the rings that pass), 0 when it fails.
double ringTest(const cv::Mat& smooth, int x, int y, const CheckerboardOptions& options);

// Gradient-orthogonality refinement of `p` over a window of half-size
// `half` px on the gradients gx, gy (CV_32F). Returns false when the
// refinement diverges (moves more than `half` from the start).
bool refineCorner(const cv::Mat& gx, const cv::Mat& gy, int half, cv::Point2d& p);

// The board's grid graph: Delaunay edges between candidates, filtered to the
// edges between adjacent corners of the board.
std::vector<std::pair<int, int>> gridEdges(const cv::Mat& smooth, const std::vector<Candidate>& candidates,
                                           const CheckerboardOptions& options);

// A connected component of the grid graph with lattice labels (i, j) per
// candidate; label.x == INT_MIN where unlabelled.
struct Labelling {
    std::vector<cv::Point> label;  // per candidate
    int count = 0;                 // labelled candidates
    bool conflict = false;         // two candidates wanted the same label
};

// Labels the component grown from the most regular quad among the
// candidates not yet in `taken` (marked true as they get labelled).
Labelling growGrid(const std::vector<Candidate>& candidates, const std::vector<std::pair<int, int>>& edges,
                   std::vector<bool>& taken);

}  // namespace keystone::vision::surface::detail
