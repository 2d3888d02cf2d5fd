// Accuracy of the planar pipeline against the rig's ground truth: the
// figures the planar issue gates on.
#pragma once

#include <Eigen/Core>
#include <optional>

#include "vision/camera.hpp"
#include "vision/planar/tracker.hpp"

namespace keystone::sim {

struct Scenario;

// The tracker configuration for a scenario: its green frame and content size,
// defaults for the rest.
vision::TrackerConfig trackerConfigFor(const Scenario& scene);

// How far the projector image's outer corners, cast through an estimated
// plane, land from where they land through the true plane (distorted camera
// pixels): the mean over the four corners.
double cornerErrorPx(const vision::ProCamPair& pair, const vision::Plane& estimate, const vision::Plane& truth);

struct RectangleQuality {
    bool valid = false;          // every content corner hit the wall
    double maxAngleErrorDeg = 0; // largest |corner angle - 90| on the wall
    double aspectError = 0;      // |(w/h) / (W/H) - 1|, w, h the mean side lengths on the wall
    bool insideProjector = false;  // all four content corners within the projector image
    double areaRatio = 0;        // wall area / area of the best upright rectangle of that aspect
};

// What the content looks like on the true wall when pre-warped by
// `prewarp` (content pixels -> projector pixels). `marginPx` is the green
// frame, for the best rectangle the area is compared with.
RectangleQuality rectangleQuality(const vision::ProCamPair& pair, const vision::Plane& truth,
                                  const Eigen::Matrix3d& prewarp, int contentWidth, int contentHeight,
                                  double marginPx);

}  // namespace keystone::sim
