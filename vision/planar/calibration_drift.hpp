// Whether the projector-camera calibration still holds, from the tracker's
// own edge points, and a better R, t when it does not.
//
// A camera knocked by a fraction of a degree on its mount (or a board that
// was dropped) changes R and t of the pair. The tracker still locks: the
// plane it fits absorbs most of the change (a turn of the camera about its
// vertical axis moves the frame's image along the baseline, which a change
// of the wall's depth and slope explains to first order), so the picture
// is pre-warped for a wall that is not there. What the plane cannot absorb
// is a small residual pattern that repeats over the wall poses; a bundle
// adjustment over the pair's extrinsics and every frame's plane removes it.
//
// The model. A refined edge point is an undistorted camera pixel x on the
// image of a projector line l_p (a side of the green frame, or the band's
// centre line). With r = Kc^-1 x the point's ray and m = n / d the plane's
// inverse-depth normal, the wall point is X = r / (m . r), and it lies on
// the projector's plane through l_p, L = Kp^T l_p, when
//     e = L . (R r + t (m . r)) = 0,
// bilinear in the unknowns. Divided by the length of the camera line's
// normal (Kc^-T (R^T L + m (t . L)), first two terms) e is the signed
// distance in camera pixels that the tracker's refinement minimises. The
// camera turned by phi (X_c' = Exp(phi) X_c) and its centre moved by s
// (camera frame) make R' = R Exp(-phi), t' = t + R s; to first order, with
// a = R^T L,
//     de/dphi = a x r,   de/ds = (m . r) a,   de/dm = (t . L) r.
// A shift along the baseline (s parallel to R^T t) is the same as scaling
// the whole scene about the projector (t and d together), which no image
// shows and the pre-warp does not depend on: s is kept perpendicular to the
// baseline, five parameters theta = (phi, s_1, s_2).
//
// Detection. Every good tracking frame adds its points' Gauss-Newton terms
// (Huber weights) over (m, theta); the frame's plane is eliminated at once
// by the Schur complement of its 3x3 block, which leaves a 5x5 normal
// matrix N_i, a gradient b_i and the frame's residual after its own plane.
// These are summed over blocks of frames, the last `windowBlocks` blocks
// kept. The window's shift is theta = -N^-1 b, its covariance
// sigma^2 N^-1 with sigma^2 the points' residual variance, and the test
// statistic the cost it removes in units of sigma^2,
//     chi2 = b^T N^-1 b / sigma^2   (chi-square with 5 degrees of freedom
//                                    for independent errors).
// Thousands of points a second make any systematic error of the edge
// location (blur, a texture under the border) "significant", so the flag
// also needs a shift that matters: `calibration suspect` when
//     chi2 >= minChiSquare  and  (|phi| >= minTurnDeg or |s| >= minShiftMm),
// over at least `minFrames` frames.
//
// Refinement. A few frames' points are kept, chosen for pose diversity
// (the frame whose pose is nearest to another's gives way to a new pose
// farther from all), and R, t are re-estimated by Gauss-Newton over theta
// and every kept frame's plane, with Huber weights; the residual before (the
// planes fitted with the old R, t) and after are reported.
//
// No heap allocation on the frame path: every buffer is sized when the
// object is made.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "vision/camera.hpp"
#include "vision/planar/plane_state.hpp"

namespace keystone::vision {

struct DriftConfig {
    bool enabled = true;
    int frameStride = 1;     // every n-th good tracking frame is used
    int blockFrames = 30;    // frames per block of normal equations
    int windowBlocks = 30;   // blocks kept: the window the estimate covers
    int minFrames = 60;      // in the window before anything is flagged
    double huberPx = 0.4;
    double minChiSquare = 30;  // 5 degrees of freedom: p < 1e-5 for independent errors
    double minTurnDeg = 0.1;
    double minShiftMm = 2.0;
    // Frames kept for the refinement: how many, their points, every
    // `storeStride`-th used frame considered, and how different a pose must
    // be (relative change of the plane's inverse-depth normal m = n / d:
    // about radians of tilt plus the relative change of distance).
    int storeFrames = 48;
    int storePoints = 160;
    int storeStride = 3;
    double storeMinPoseChange = 0.015;
    int minRefineFrames = 16;
    // The refinement is refused when the kept poses leave the turn or the
    // shift this uncertain (one standard deviation).
    double maxRefineTurnSigmaDeg = 0.03;
    double maxRefineShiftSigmaMm = 1.0;
    int refineIterations = 8;
    // Frames seen while searching, the candidate refused (PlanarTracker):
    // used when the pair's best plane leaves at most this rms, camera px (a
    // pitch knock of 0.3 degree leaves 2.4 px on the simulated rig's
    // 640x480 camera).
    bool useSearchFrames = true;
    double maxSearchResidualPx = 5.0;
};

// An edge point of a refined frame: undistorted camera pixel, and the
// projector line it lies on (an index into the lines given to
// CalibrationDrift).
struct DriftPoint {
    Eigen::Vector2d point;
    int line = 0;
};

struct DriftEstimate {
    int frames = 0;          // in the window
    long points = 0;
    bool enough = false;     // frames >= minFrames
    // The camera's turn (degrees, about its x right, y down, z forward
    // axes) and shift (mm, camera frame, perpendicular to the baseline)
    // against the calibration, and their standard deviations.
    Eigen::Vector3d turnDeg = Eigen::Vector3d::Zero();
    Eigen::Vector3d shiftMm = Eigen::Vector3d::Zero();
    double turnSigmaDeg = 0;   // of |turn|, the largest axis's
    double shiftSigmaMm = 0;
    double rotationDeg = 0;    // |turnDeg|
    double translationMm = 0;  // |shiftMm|
    double chiSquare = 0;
    double residualPx = 0;    // rms of the points after each frame's own plane
    double explainedPx = 0;   // rms the shift would remove: sqrt(chi2 sigma^2 / points)
    bool suspect = false;
};

struct DriftRefinement {
    ProCamPair pair;         // with the refined R, t
    int frames = 0;          // kept frames used
    long points = 0;
    double residualBeforePx = 0;  // rms, planes fitted with the old R, t
    double residualAfterPx = 0;   // rms, planes and R, t fitted together
    Eigen::Vector3d turnDeg = Eigen::Vector3d::Zero();  // applied, as in DriftEstimate
    Eigen::Vector3d shiftMm = Eigen::Vector3d::Zero();
    double turnSigmaDeg = 0;
    double shiftSigmaMm = 0;
};

// The kept frames, as the refinement needs them (a copy can go to another
// thread).
struct DriftSamples {
    ProCamPair pair;
    std::array<Eigen::Vector3d, 8> projectorLines{};
    struct Frame {
        PlaneState plane;
        int first = 0, count = 0;  // into points
    };
    std::vector<Frame> frames;
    std::vector<DriftPoint> points;
};

class CalibrationDrift {
public:
    // `projectorLines`: the lines the points' indices name, homogeneous, in
    // projector pixels (EdgeRefiner::projectorLines()).
    CalibrationDrift(const ProCamPair& pair, const std::array<Eigen::Vector3d, 8>& projectorLines, DriftConfig config);

    // One good tracking frame: its refined edge points and plane.
    void add(std::span<const DriftPoint> points, const PlaneState& plane);
    DriftEstimate estimate() const;
    DriftSamples samples() const;
    // Forgets everything (a new calibration).
    void reset();
    const DriftConfig& config() const { return config_; }
    int framesUsed() const { return framesUsed_; }
    int posesKept() const;

private:
    struct Block {
        Eigen::Matrix<double, 5, 5> N = Eigen::Matrix<double, 5, 5>::Zero();
        Eigen::Matrix<double, 5, 1> b = Eigen::Matrix<double, 5, 1>::Zero();
        double cost = 0;
        long points = 0;
        int frames = 0;
    };
    struct Stored {
        PlaneState plane;
        Eigen::Vector3d m = Eigen::Vector3d::Zero();
        int count = 0;
        uint64_t sequence = 0;  // when it was kept, in used frames
        bool used = false;
    };
    void store(std::span<const DriftPoint> points, const PlaneState& plane);

    ProCamPair pair_;
    std::array<Eigen::Vector3d, 8> lines_;
    DriftConfig config_;
    Eigen::Matrix3d Kinv_;
    std::array<Eigen::Vector3d, 8> L_;  // the lines as planes through the projector's centre: Kp^T l_p
    Eigen::Matrix<double, 3, 2> U_;  // camera-frame directions perpendicular to the baseline
    std::vector<Block> blocks_;      // ring of windowBlocks
    size_t nextBlock_ = 0;
    Block current_;
    std::vector<Stored> stored_;
    std::vector<DriftPoint> storedPoints_;  // storeFrames x storePoints
    uint64_t sequence_ = 0;  // used frames so far
    int goodFrames_ = 0;     // for frameStride
    int framesUsed_ = 0;
};

// The pair with R, t re-estimated from the kept frames; nullopt with the
// reason in `*why` when they are too few or their poses too alike.
std::optional<DriftRefinement> refineCalibration(const DriftSamples& samples, const DriftConfig& config,
                                                 std::string* why);

// The plane that fits the points best for the pair (Gauss-Newton from
// `initial`, Huber weights): what the tracker's refinement finds.
PlaneState fitDriftPlane(const ProCamPair& pair, const std::array<Eigen::Vector3d, 8>& projectorLines,
                         std::span<const DriftPoint> points, const PlaneState& initial, double huberPx = 0.4);

// The rms distance, camera px, of the points to their lines' images under
// the pair and the plane.
double driftResidualPx(const ProCamPair& pair, const std::array<Eigen::Vector3d, 8>& projectorLines,
                       std::span<const DriftPoint> points, const PlaneState& plane);

// The camera turn phi (radians) and shift s (metres, camera frame) applied
// to a pair: R' = R Exp(-phi), t' = t + R s. The simulator's knocked camera
// and the refinement's result both use it.
ProCamPair turnCamera(const ProCamPair& pair, const Eigen::Vector3d& phi, const Eigen::Vector3d& s);

}  // namespace keystone::vision
