// Detection of the green frame's quadrangle in one camera frame (seed 000,
// Part 2): Hough line segments over the green-chroma Canny map, merged into
// lines, and the quadrangle among them that meets the seed's criteria - each
// side longer than a threshold, opposite sides of similar length, every
// angle within 30-150 degrees, the sides covered by edge segments, near the
// image centre - and, beyond the seed, that is green just inside each side
// and not green just outside it (which rejects the frame's inner edge and
// anything that is not the frame).
#pragma once

#include <optional>
#include <vector>
#include <opencv2/core.hpp>

#include "vision/region.hpp"

namespace keystone::vision {

struct DetectorConfig {
    double minSideFraction = 0.12;   // of the edge map's smaller dimension
    double minOppositeRatio = 0.5;   // shorter / longer opposite side
    double minAngleDeg = 30;
    double maxAngleDeg = 150;
    double minOverlap = 0.5;         // of each side covered by edge pixels
    double maxCentreOffset = 0.35;   // quad centre from image centre, fraction of the size
    double minGreenFraction = 0.6;   // of each side's points green inside, not outside
    // The green band's expected width, edge-map px: green is looked for
    // across it inside a side and beyond it outside.
    double bandPx = 3.6;
    int houghThreshold = 25;
    int maxLines = 14;
};

struct Detection {
    Quad2 corners;  // distorted camera pixels (full resolution), TL TR BR BL
    double score = 0;
};

// edges: Canny map, dilated: the same dilated by one pixel, chroma: green
// excess; all at `scale` times the camera resolution.
std::optional<Detection> detectGreenFrame(const cv::Mat& edges, const cv::Mat& dilated, const cv::Mat& chroma,
                                          double scale, const DetectorConfig& config = {});

// The best `maxCandidates` quadrangles, best first, no two with all four
// corners within a few pixels of each other: the caller verifies them in
// turn (a green poster beside the frame can make a larger quadrangle that
// passes these tests but not the calibration's).
std::vector<Detection> detectGreenFrameCandidates(const cv::Mat& edges, const cv::Mat& dilated, const cv::Mat& chroma,
                                                  double scale, const DetectorConfig& config, int maxCandidates);

// A straight edge of green the detector found: n . x = rho in distorted
// camera pixels (full resolution), n a unit normal; `support` is the length
// of the Hough segments behind it, edge-map px.
struct GreenLine {
    Eigen::Vector2d n = Eigen::Vector2d::UnitX();
    double rho = 0;
    double support = 0;
};

// The merged Hough lines of the edge map, best supported first (at most
// config.maxLines): what the quadrangle search works on, for the caller's
// hypotheses when no quadrangle is found (a corner off the camera's view).
std::vector<GreenLine> detectGreenLines(const cv::Mat& edges, double scale, const DetectorConfig& config);

}  // namespace keystone::vision
