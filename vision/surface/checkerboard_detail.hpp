// The stages of the checkerboard detector, internal to vision/surface.
#pragma once

#include <opencv2/core.hpp>
#include <utility>
#include <vector>

#include "vision/surface/checkerboard.hpp"

namespace keystone::vision::surface::detail {

// A corner candidate: position (camera px), the contrast between its
// bright and dark sectors and the level half-way between them (grey
// levels).
struct Candidate {
    cv::Point2d p;
    double contrast = 0;
    double mid = 0;
};

// Scratch images of one detection, kept from one detection to the next on
// the same thread: the images keep their sizes from frame to frame, so
// their memory is allocated (and its pages faulted in) once, not per call.
struct Workspace {
    cv::Mat gray, smooth, half, quarter;                          // CV_8U
    cv::Mat f, response;                                        // CV_32F, half resolution
    cv::Mat sum, sqSum;                                         // CV_64F, integral images of f
    cv::Mat lo8, hi8, lo, hi;                                   // the shading envelope
    std::vector<float> patch;                                   // refinement
};
Workspace& threadWorkspace();

// The first pass at half (or quarter) resolution: seeds, the local maxima
// of a contrast-normalised saddle response, only the strongest
// `perCorner` x `expected` (the board's corner count) + 64. `half` is the
// pyrDown of the lightly smoothed grey image (CV_8U), or its pyrDown.
struct Seed {
    float r;   // response
    int x, y;  // px of the image the seeds were found in
};
std::vector<Seed> findSeeds(const cv::Mat& half, Workspace& ws, const CheckerboardOptions& options, int expected,
                            int perCorner);

// How the seeds are screened on `half` before the full-resolution ring
// test: the whole ring test at half the radii (strict), any one ring
// (lenient), or not at all; coarse: the seeds are at quarter resolution,
// the strict screen at the nearest half-resolution pixels.
enum class Screen { Coarse, Strict, Lenient, None };

// The ring test around the seeds on `smooth` (full resolution), merged by
// clustering: integer-precision corner candidates.
std::vector<Candidate> findCandidates(const cv::Mat& smooth, const cv::Mat& half, const std::vector<Seed>& seeds,
                                      const CheckerboardOptions& options, Screen screen);

// Sun et al.'s ring test at pixel (x, y): the rings of radius r show four
// dark/bright transitions, opposite sectors alike. Returns the contrast
// (mean bright - mean dark over the rings that pass), 0 when it fails;
// `mid`, when given, gets the level half-way between bright and dark.
double ringTest(const cv::Mat& smooth, int x, int y, const CheckerboardOptions& options, double* mid = nullptr);
// The cheap screen before the ring test: whether any one of the rings
// (mid, max, min radius) around (x, y) passes. Run on the half-resolution
// image with half the radii, it rejects most seeds of a textured background
// with one small ring instead of a dozen full ring tests.
bool ringScreen(const cv::Mat& img, int x, int y, const CheckerboardOptions& options);

// The local bright and dark envelopes of the image (the shading of the
// surface, vignetting, daylight), over about one square of `spacing` px, at
// reduced resolution (`half`, or `quarter`, its pyrDown, for squares from
// 24 px) and only around `region` (full-resolution px): full-resolution
// pixel x sits at (x - offset) / scale - origin.x in them.
struct Envelope {
    const cv::Mat* lo = nullptr;  // CV_32F
    const cv::Mat* hi = nullptr;  // CV_32F
    double scale = 1, offset = 0;
    cv::Point origin;
};
Envelope shadingEnvelope(const cv::Mat& half, const cv::Mat& quarter, double spacing, const cv::Rect2d& region,
                         Workspace& ws);

// Gradient-orthogonality refinement of `p` over a window of half-size
// `half` px on `smooth` normalised by the envelope (the gradients of a
// small patch around the corner only). Returns false when the refinement
// diverges (moves more than `half` from the start) or leaves the image.
bool refineCorner(const cv::Mat& smooth, const Envelope& envelope, int half, cv::Point2d& p,
                  std::vector<float>& scratch);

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
