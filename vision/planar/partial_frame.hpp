// Plane hypotheses from three sides of the green frame, for when the fourth
// is off the camera's view (a narrow lens, the camera turned): the detector
// then finds no quadrangle, but the frame is known in projector space, so
// three of its sides fix the plane (each side's image is a line, two
// numbers each, against the plane's three) and the calibration predicts the
// fourth.
//
// Every detected line is matched to the side of the projector image whose
// image it is near on a plane at a typical distance (camera and projector a
// few centimetres apart: the frame's image moves by the parallax alone,
// tens of pixels at most); for each choice of three sides with a line each,
// (p, q, w) are fitted by Gauss-Newton so that points of the detected lines
// lie on the predicted images of their sides. The caller verifies each
// hypothesis with the refinement, which sees only the sides in view.
#pragma once

#include <vector>

#include "vision/camera.hpp"
#include "vision/planar/detector.hpp"
#include "vision/planar/plane_state.hpp"

namespace keystone::vision {

struct PartialFrameConfig {
    double maxAngleDeg = 12;    // a line's angle from its side's predicted image
    double maxOffsetPx = 60;    // its distance from the predicted side's ends, camera px
    double maxResidualPx = 3;   // rms of the fitted lines' points
    int maxHypotheses = 4;
};

// Hypotheses, best fitting first. `lines` in distorted camera pixels.
std::vector<PlaneState> threeSideHypotheses(const ProCamPair& pair, const std::vector<GreenLine>& lines,
                                            const PartialFrameConfig& config = {});

}  // namespace keystone::vision
