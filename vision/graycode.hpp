// Structured light for the projector-camera calibration with a printed
// checkerboard (the method of Moreno and Taubin, "Simple, accurate, and
// robust projector-camera calibration", 3DIMPVT 2012): the projector shows
// a sequence that codes every projector column and row, the camera decodes,
// per pixel, which projector pixel lit it, and each board corner found by
// the camera is carried into the projector image by a homography fitted to
// the decoded pixels around it.
//
// The code: a Gray code of stripes half a phase period wide (each bit frame
// shown with its inverse, so every pixel has its own threshold), refined by
// an N-step sinusoidal phase shift of period `periodPx`. The Gray code says
// which half period a pixel is in, robustly (at a stripe edge only one bit
// changes, so a misread bit moves the stripe by one, a quarter period from
// where the pixel is); the phase says where in the period, to a small
// fraction of a projector pixel; the phase is unwrapped to the period that
// puts it nearest the stripe's centre.
//
// Frames, in order (BGR8, projector size):
//   0 white, 1 black,
//   columns: per Gray bit, coarsest first, the bit then its inverse; then
//            the phase steps;
//   rows:    the same.
// Pure: images in, numbers out.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "vision/camera.hpp"

namespace keystone::vision {

struct GrayCodeOptions {
    int width = 854;          // projector image size
    int height = 480;
    int periodPx = 16;        // phase period, projector px (even)
    int phaseSteps = 4;       // frames per phase sequence (>= 3)
    double gamma = 2.2;       // projector and camera transfer: the sinusoid is drawn, and decoded, in linear light

    // Gray bits for the half-period stripes across `extent` pixels.
    int bits(int extent) const;
    int columnBits() const { return bits(width); }
    int rowBits() const { return bits(height); }
    int frameCount() const { return 2 + 2 * (columnBits() + rowBits()) + 2 * phaseSteps; }
};

// The sequence, in the order above.
std::vector<cv::Mat> grayCodePatterns(const GrayCodeOptions& options);

struct GrayCodeDecodeOptions {
    // A pixel is decoded where white - black is at least this many grey
    // levels (8-bit; off the lit area, in shadow, on the dark wall far
    // behind the board the projector barely shows) ...
    double minContrast = 12;
    // ... and each phase sequence's modulation is at least this fraction
    // of white - black in linear light (a pixel that straddles a depth
    // edge sees two phases and a weak sinusoid).
    double minModulation = 0.15;
};

// Per camera pixel (distorted camera image), the projector pixel that lit
// it: x, y (CV_32F, projector px, pixel centres at integers) and weight
// (CV_32F, the inverse of the position's variance up to a common factor;
// 0 where the pixel is not decoded, and then x, y are NaN).
struct ProjectorCoordinates {
    cv::Mat x, y, weight;
};

// `frames` are the camera's views of grayCodePatterns, in their order.
// Throws std::invalid_argument on a wrong count or mismatched sizes.
ProjectorCoordinates decodeGrayCode(const std::vector<cv::Mat>& frames, const GrayCodeOptions& options,
                                    const GrayCodeDecodeOptions& decode = {});

struct LocalHomographyOptions {
    // The window around a corner: half its side, as a fraction of the
    // distance to the nearest neighbouring corner (the board's plane spans
    // at least one square round every inner corner, and a paper margin
    // more).
    double windowFraction = 0.8;
    int minPixels = 40;       // decoded pixels a window needs
    double rejectSigma = 3.0; // pixels off the fit by more than this many robust sigmas are dropped, and it is refitted
};

// Each board corner (distorted camera px, row-major `inner`) carried into
// the projector image: a homography from undistorted camera pixels to the
// decoded projector coordinates (exact for a plane seen by a pinhole camera
// and a projector without distortion), fitted by weighted DLT to the
// window's pixels and applied to the corner. nullopt for a corner whose
// window has too few decoded pixels.
std::vector<std::optional<Eigen::Vector2d>> cornersInProjector(const ProjectorCoordinates& coords,
                                                               const CameraModel& camera,
                                                               const std::vector<Eigen::Vector2d>& corners,
                                                               cv::Size inner,
                                                               const LocalHomographyOptions& options = {});

}  // namespace keystone::vision
