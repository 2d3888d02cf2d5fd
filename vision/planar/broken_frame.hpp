// Whether the green frame lies on one plane at all: a frame that runs over
// the edge of the wall onto a surface behind it (a recess, a room beyond a
// door) is two pieces, and with a horizontal baseline one wrong plane fits
// both nearly as well as the right one fits a whole frame. The parallax of
// the two surfaces is along the epipolar lines, almost along the top and
// bottom sides: the right side, all on the far surface, moves by pixels and
// the plane yaws to follow it, while the top and bottom sides, which carry
// the depth step across them, move by a few tenths of a pixel only. That
// little is the evidence: against the fitted plane, the points of each of
// those two sides step where the wall ends.
//
// For each side the residuals are fitted as r = a + b u + c [u > u_k] over
// the splits u_k (u the position along the side in projector pixels, so
// that opposite sides are compared at the same projector column or row),
// and the step c is turned into a depth step with the side's own parallax
// at the split (the residual one percent more depth there moves it by). A
// frame is broken when two opposite sides step significantly, at about the
// same place, by a depth step of the same sign and size, and large enough to
// be a second surface. A picture frame's moulding, a green poster, chroma
// blocks or a 2 px frame make steps on one side, or small ones, or ones the
// parallax cannot explain; a surface edge crossing the frame makes both.
#pragma once

#include <array>
#include <vector>

#include "vision/camera.hpp"
#include "vision/planar/plane_state.hpp"
#include "vision/planar/refine.hpp"

namespace keystone::vision {

struct BrokenFrameConfig {
    bool enabled = true;
    double minSigmas = 6.0;        // the step, in standard errors of the two-part fit
    double minDepthStep = 0.15;    // relative depth step, both sides
    double maxDepthRatio = 2.5;    // between the two sides' depth steps
    double maxApart = 0.2;         // between the two sides' split positions, of the side's length
    double minPart = 1.0 / 6;      // of a side's points, either side of the split
    double minParallaxPx = 0.002;  // residual per percent of depth at the split; below it a step is no depth step
    int minPoints = 24;            // a side with fewer points is not judged
};

// One side's largest step.
struct SideStep {
    bool found = false;
    double at = 0;      // split position along the side, 0..1 in projector pixels
    double stepPx = 0;  // c, camera px
    double sigmas = 0;  // |c| / its standard error
    double depth = 0;   // relative depth step the parallax makes of it: the part past the split against the part before
};

class BrokenFrameCheck {
public:
    BrokenFrameCheck(const ProCamPair& pair, BrokenFrameConfig config, int pointsPerSide);

    // Whether the observations (EdgeRefiner::observations(), on
    // `projectorLines`) against the plane `s` show the frame on two surfaces.
    bool broken(const std::vector<EdgeRefiner::Observation>& observations,
                const std::array<Eigen::Vector3d, 8>& projectorLines, const PlaneState& s);
    // Per side (top, right, bottom, left), after broken().
    const std::array<SideStep, 4>& steps() const { return steps_; }

private:
    struct Point {
        double u, r, g;  // position along the side (0..1), residual, residual change per percent of depth
    };
    SideStep largestStep(std::vector<Point>* points) const;

    ProCamPair pair_;
    BrokenFrameConfig config_;
    std::array<std::vector<Point>, 4> points_;
    std::array<SideStep, 4> steps_{};
};

}  // namespace keystone::vision
