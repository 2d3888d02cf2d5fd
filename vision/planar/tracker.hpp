// The planar pipeline of seed 000 for one camera frame at a time: detect the
// green frame while searching, track the plane with the particle filter,
// refine it to sub-pixel accuracy, smooth it, and compute the correction.
#pragma once

#include <memory>
#include <optional>
#include <opencv2/core.hpp>

#include "vision/camera.hpp"
#include "vision/planar/broken_frame.hpp"
#include "vision/planar/calibration_drift.hpp"
#include "vision/planar/detector.hpp"
#include "vision/planar/green_edges.hpp"
#include "vision/planar/partial_frame.hpp"
#include "vision/planar/particle_filter.hpp"
#include "vision/planar/refine.hpp"
#include "vision/planar/smoothing.hpp"
#include "vision/rectangle.hpp"

namespace keystone::vision {

enum class TrackState { Searching, Tracking };
const char* toString(TrackState s);

enum class FilterScalar { Float, Fixed };

struct TrackerConfig {
    int greenFramePx = 12;
    int contentWidth = 1280;
    int contentHeight = 720;
    FilterScalar scalar = FilterScalar::Float;
    ParticleFilterConfig filter;
    EdgeConfig edges;
    DetectorConfig detector;
    RefineConfig refine;
    SmoothingConfig smoothing;
    // Lock is lost when the best particle covers less than this fraction of
    // the sample points, or the refinement keeps less than `minInlierFraction`
    // of its points, for `lossFrames` frames in a row.
    double lossScore = 0.3;
    double minInlierFraction = 0.3;
    int lossFrames = 3;
    // A candidate drives the picture only when the refinement found the
    // band the calibration predicts on at least `lockSides` sides, each
    // side in view covered on `lockSideFraction` of its points, and fits
    // them within `lockRmsPx`: one plane through four (or, with a corner off
    // the view, three) sides. While tracking a frame whose sides fall under
    // `trackSideFraction` counts as bad.
    int lockSides = 3;
    double lockSideFraction = 0.5;
    double lockRmsPx = 0.5;
    double trackSideFraction = 0.25;
    // While tracking, a refined plane that moves a corner of the frame's
    // image by more than this from the last frame's plane is not taken: the
    // frame's image moves by parallax alone (the rig is rigid), a fraction
    // of a pixel a frame even on a fast pan, so such a jump is a side caught
    // on other green (the band on a hand in front of the wall).
    double maxJumpPx = 1.5;
    // A frame on two surfaces (over the wall's edge) is not one plane: it
    // neither locks nor, while tracking, counts as a good frame
    // (vision/planar/broken_frame.hpp).
    BrokenFrameConfig brokenFrame;
    int lockCandidates = 4;  // detector quadrangles verified per searching frame
    // Without a verified quadrangle, plane hypotheses from three sides
    // (vision/planar/partial_frame.hpp), verified the same way.
    bool threeSideSearch = true;
    PartialFrameConfig partial;
    // Whether the calibration still fits the tracked frames
    // (vision/planar/calibration_drift.hpp).
    DriftConfig drift;
    // Move the particle cloud onto each frame's refined plane (off only to
    // check that the tests notice a filter that does not follow).
    bool shiftFilterOntoRefinement = true;
};

// The green frame's expected width in camera pixels: greenFramePx scaled by
// the ratio of the camera's focal length to the projector's (camera and
// projector are a few centimetres apart, so their distances to the wall
// nearly cancel).
double expectedFrameWidthPx(const ProCamPair& pair, double greenFramePx);

struct TrackResult {
    TrackState state = TrackState::Searching;
    std::optional<Plane> plane;          // the tracked plane (unsmoothed)
    Eigen::Matrix3d H_cam_proj = Eigen::Matrix3d::Identity();
    std::optional<Correction> correction;  // from the smoothed plane
    double filterScore = 0;
    int edgePoints = 0;
    double residualPx = 0;
    int sidesSeen = 0;               // sides the refinement found the band on
    // The camera's exposure and the projector's colour sequence interfere:
    // the band is seen only in bands of rows (several gaps along both the
    // left and the right side) on most of the last frames. For `status`.
    bool exposureInterference = false;
    // The refined frame's sides step as a frame on two surfaces does (over
    // the edge of the wall): this frame's plane was not taken (tracking) or
    // a candidate that passed every other check was refused (searching).
    bool brokenFrame = false;
};

// The filter core behind a scalar-independent face.
class FilterCore {
public:
    virtual ~FilterCore() = default;
    virtual void reset(const PlaneState& s, double spread) = 0;
    virtual void predict() = 0;
    virtual FilterScore update(const EdgeMapView& edges) = 0;
    virtual PlaneState estimate() const = 0;
    virtual void resample() = 0;
    virtual void shift(const PlaneState& delta) = 0;
};

std::unique_ptr<FilterCore> makeFilterCore(const ProCamPair& pair, const ParticleFilterConfig& config,
                                           FilterScalar scalar);

class PlanarTracker {
public:
    PlanarTracker(const ProCamPair& pair, const TrackerConfig& config);

    // One camera frame (BGR8, camera size); `timestamp` in seconds.
    TrackResult process(const cv::Mat& bgr, double timestamp);
    // Forgets the lock: the next frame starts a new search.
    void reset();
    TrackState state() const { return state_; }
    const ProCamPair& pair() const { return pair_; }
    const TrackerConfig& config() const { return config_; }
    // The calibration check over the tracked frames.
    const CalibrationDrift& drift() const { return drift_; }

private:
    std::optional<PlaneState> search(const cv::Mat& bgr);
    // The checks a refined plane passes before it may drive the picture.
    bool verified(const RefineResult& r);
    // A searching frame's refused candidate into the calibration check
    // when it is the whole frame; whether it was taken.
    bool driftFromSearch(const cv::Mat& bgr, const RefineResult& refined);
    // Whether the refinement's points show the frame on two surfaces.
    bool brokenFrame(const RefineResult& r);
    void finish(const PlaneState& s, double timestamp, TrackResult* out);
    // Largest move of a corner of the frame's image from the last tracked
    // plane to `s`, camera px.
    double jumpPx(const PlaneState& s) const;

    ProCamPair pair_;
    TrackerConfig config_;
    GreenEdges edges_;
    std::unique_ptr<FilterCore> filter_;
    EdgeRefiner refiner_;
    BrokenFrameCheck broken_;
    PlaneSmoother smoother_;
    CalibrationDrift drift_;
    std::vector<DriftPoint> driftPoints_;  // the refined frame's points, for drift_
    std::optional<Correction> lastCorrection_;
    PlaneState lastState_;  // the plane the last tracking frame gave
    TrackState state_ = TrackState::Searching;
    int badFrames_ = 0;
    bool refusedBroken_ = false;  // this searching frame refused a candidate as on two surfaces
    unsigned bandedHistory_ = 0;  // one bit a frame, newest lowest: the band seen only in bands of rows
    double lastTimestamp_ = 0;
    bool haveTimestamp_ = false;
};

}  // namespace keystone::vision
