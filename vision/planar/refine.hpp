// Sub-pixel refinement of the plane from the green frame's outer edge, so
// that the estimate is not limited by the particles' spacing.
//
// For sample points along each side of the projector image, the current
// plane predicts where the side crosses the camera image. Along the side's
// normal there, a green profile is read in linear light and the edge is
// placed where it crosses halfway between the green border's level and the
// wall's: under any symmetric blur (projector defocus, camera optics) that
// is where the step is, which the point of steepest 8-bit gradient is not
// once gamma has bent the profile.
//
// The profile is the green excess G - (R + B) / 2 in linear light. The
// frame adds light to G only, so R and B show the wall's albedo alone: where
// they change across the edge (a door casing or a picture frame running
// under the border) the point is not used. The observed points are undistorted,
// and (p, q, w) are fitted by Gauss-Newton with Huber weights so that each
// lies on the image of its side: the side of the projector image is a line
// l_p, whose image in undistorted camera pixels is l_c = H_cam_proj^-T l_p,
// and the residual is the point's signed distance to l_c.
//
// A thin frame (under `thinBandPx` camera pixels wide where the plane puts
// it) is a ridge, not a step: its inner edge is within the blur of the
// outer one, no plateau is flat and the halfway level of the attenuated
// peak lies outside the edge. There both flanks are located at half the
// height above their own base and the point is their midpoint, fitted to
// the band's centre line (the projector line greenFramePx / 2 inside the
// outer side): under symmetric blur that is unbiased whatever the width.
// The band's measured width is checked against the calibration's
// prediction, so a green line of another width (content, a poster) is not
// taken for the frame.
//
// No heap allocation after construction: the buffers are sized for the
// largest case up front.
#pragma once

#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "vision/camera.hpp"
#include "vision/planar/plane_state.hpp"

namespace keystone::vision {

struct RefineConfig {
    int pointsPerSide = 96;
    double searchPx = 6.0;       // first pass: how far along the normal to look, camera px
    double finalSearchPx = 2.0;  // second pass, around the first pass's fit
    // First pass while tracking: the filter's estimate is within a pixel or
    // so, and a wider search reaches green that is not the frame (the band
    // cast onto a hand in front of the wall, parallax-shifted by several
    // pixels along a side).
    double trackSearchPx = 2.5;
    double minStep = 0.05;       // linear-light green excess step an edge needs (0..1)
    // Of R+B across the edge, relative: a green object (R+B near nothing
    // under it) fails by far. Chroma subsampling (MJPEG, NV12, YUYV) leaks
    // part of the band's contrast into R+B under it; that leak, a fraction
    // of the green step, is measured over the frame's points and taken out
    // first, up to `maxChromaLeak`.
    double maxAlbedoChange = 0.25;
    double maxChromaLeak = 0.3;
    // A thin band (a ridge) is as narrow as the camera's chroma blocks:
    // where the camera leaks (above `lumaEdgeLeak`), the leak under it
    // varies from point to point with the band's phase against the block
    // grid (MJPEG 4:2:0 at 320x240 with a 2 px band: 0.08 to 0.32 of the
    // green step, median 0.17). A ridge point's albedo test then allows
    // this many robust standard deviations of the frame's own ridge leaks
    // on top of `maxAlbedoChange`; without subsampling the spread is not
    // used and the test is the plain one.
    double ridgeLeakSigmas = 2.0;
    // Above this leak (followed over frames) the wide band's edges are
    // located in the luma, which chroma subsampling leaves sharp.
    double lumaEdgeLeak = 0.03;
    // Every this many calls the frame is also refined with its edges located
    // the other way (green excess or luma), and the way whose points fit
    // with the smaller rms, followed over calls (log of the ratio), is taken:
    // luma from below -lumaStraighterOn, back to the green excess above
    // -lumaStraighterOff. 0: never (the chroma leak alone decides).
    int compareEvery = 8;
    double lumaStraighterOn = 0.15, lumaStraighterOff = 0.05;
    double maxPlateauVariation = 0.3;  // of the step, on either side of the edge
    double gamma = 2.2;          // camera transfer curve
    double huberPx = 0.4;
    double minOutlierCutPx = 0.15;  // the MAD outlier cut never goes below this
    int iterations = 6;
    double greenFramePx = 12;    // width of the projected green band, projector px
    double thinBandPx = 3.2;     // below this width in camera px the band is treated as a ridge
};

struct RefineResult {
    bool ok = false;
    PlaneState state;
    int points = 0;       // observed edge points used
    int inliers = 0;      // within 1 px of the fit
    double rmsPx = 0;     // of the inliers
    double fraction = 0;  // inliers / points sampled
    std::array<int, 4> sideInliers{};  // per side (top, right, bottom, left)
    // Of the sides in view, the inlier fraction of the worst of the best
    // three, and how many sides had at least a quarter of their points.
    double minSideFraction = 0;
    int sidesSeen = 0;
    // Along each side in view, the runs of points where no band was found
    // between points where it was: a hand makes one, a DLP projector's
    // colour fields under a short rolling-shutter exposure (green only in
    // bands of rows) make several on the left and right sides.
    std::array<int, 4> sideGaps{};
    // The camera's chroma leak the albedo test took out (R+B under the
    // band per unit of green step; about 0 without chroma subsampling).
    double chromaLeak = 0;
};

class EdgeRefiner {
public:
    EdgeRefiner(const ProCamPair& pair, RefineConfig config);

    // `searchPx`: the first pass's range (default `RefineConfig::searchPx`).
    RefineResult refine(const cv::Mat& bgr, const PlaneState& initial);
    RefineResult refine(const cv::Mat& bgr, const PlaneState& initial, double searchPx);

    struct Observation {
        Eigen::Vector2d point;  // undistorted camera pixels
        int side;
        int line;  // index into projectorLines(): 2 side for the outer edge, 2 side + 1 for the band's centre
    };
    // After a refine() that returned ok: the points of its last fit.
    const std::vector<Observation>& observations() const { return observations_; }
    // After a refine() that returned ok: its final pass's points as each
    // side's own straight-line consensus left them, before the joint plane
    // fit dropped the ones it does not explain. Located along each side's
    // normal and checked against their own side alone, they do not depend
    // on the plane the pair predicts, which the calibration check needs
    // (vision/planar/calibration_drift.hpp): the joint fit's outlier cut
    // removes exactly the points that show a stale calibration.
    const std::vector<Observation>& lineObservations() const { return lineObservations_; }
    // The frame's sides located with no calibration at all: from
    // `H_cam_proj` (a refined plane's, wherever the pair puts the sides), the
    // band searched `searchPx` along each side's normal, each side's points
    // checked against their own line, the image of the frame fitted as a
    // free homography (eight parameters: four lines), and the band located
    // again around that; the points into lineObservations(). A camera
    // knocked since calibration puts sides pixels away from where any plane
    // of the pair does, and the pair's own refinement then loses them
    // (vision/planar/free_edges.cpp). Returns the rms of the points about
    // the free fit, or a negative number when a side has fewer than
    // `minPerSide` points.
    double locateFree(const cv::Mat& bgr, const Eigen::Matrix3d& H_cam_proj, double searchPx, int minPerSide);
    // The lines the observations lie on, homogeneous, projector pixels.
    const std::array<Eigen::Vector3d, 8>& projectorLines() const { return sideLines_; }

private:
    // R+B (linear) under the band and outside it, and the green step
    // between them, for the albedo test.
    struct AlbedoCheck {
        double band = 0, outside = 0, greenStep = 0;
        bool ridge = false;  // from observeRidge (a thin band)
    };
    // Finds the edge along the predicted sides; returns the number found.
    void countGaps(RefineResult* result) const;
    int observe(const cv::Mat& bgr, const PlaneState& state, double searchPx);
    // The same along the sides' images under any homography (projector to
    // undistorted camera pixels).
    int observe(const cv::Mat& bgr, const Eigen::Matrix3d& H_cam_proj, double searchPx);
    // Gauss-Newton steps of a free homography on observations_.
    bool fitHomography(Eigen::Matrix3d* H_cam_proj, int iterations) const;
    // One refinement in the chosen (or forced) way; `primary`: the call's
    // own, which also follows the chroma leak.
    RefineResult refineOnce(const cv::Mat& bgr, const PlaneState& initial, double searchPx, bool primary);
    bool fit(PlaneState* state, int iterations);
    // The observation's line in undistorted camera pixels for a state.
    void imageLines(const PlaneState& s, std::array<Eigen::Vector3d, 8>* lines) const;
    // Signed distance of each observation to its line, into residual_.
    void residuals(const PlaneState& s);
    // Thin-band point: returns false where no clean ridge of the predicted
    // width is found.
    bool observeRidge(double bandPx, int half, double searchPx, double* crossing, int* line, AlbedoCheck* albedo) const;
    // Drops the points whose R+B changes across the edge more than the
    // camera's chroma leak explains.
    void rejectAlbedoChanges();
    // Drops the points that do not lie on a straight line with the rest of
    // their side.
    void rejectOffLine();
    // Linear-light (green excess, (R + B) / 2) at a sub-pixel position,
    // NaN outside the image.
    // Also the encoded luma Y' and its part 0.299 R' + 0.114 B' (0..1).
    Eigen::Vector4d sample(const cv::Mat& bgr, double x, double y) const;
    double encodedToLinear(double v) const {
        const double u = v * kFine;
        const int k = std::min(kFine - 1, static_cast<int>(u));
        return linearFine_[k] + (u - k) * (linearFine_[k + 1] - linearFine_[k]);
    }

    ProCamPair pair_;
    RefineConfig config_;
    // Projector lines, homogeneous: for each side (top, right, bottom,
    // left) the outer edge and the band's centre line.
    std::array<Eigen::Vector3d, 8> sideLines_;
    std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> samples_;  // projector point, outward normal
    std::vector<int> sampleSide_;
    std::vector<Observation> observations_, kept_, lineObservations_;
    std::vector<AlbedoCheck> albedoChecks_;  // per observation, until the albedo test
    std::vector<int> observedSamples_;       // per observation, until the albedo test: its sample
    double lastChromaLeak_ = 0;
    std::vector<Eigen::Vector2d> points_;
    std::vector<double> profile_;
    std::vector<double> albedo_;
    std::vector<double> ridgeLeaks_;  // per ridge observation: its |leak - the frame's|, for the spread
    std::vector<double> luma_, nonGreen_;  // encoded Y' and 0.299 R' + 0.114 B' along the profile
    // The chroma leak followed over frames, and whether edges are located
    // in the luma (chroma subsampled).
    double chromaLeakFilter_ = 0;
    bool lumaEdges_ = false;
    // The comparison of the two ways (RefineConfig::compareEvery): calls so
    // far, the followed log rms ratio (luma over green excess), whether luma
    // is the straighter, and the way the next observe() is made to use
    // (-1: the chosen one, 0 green excess, 1 luma).
    unsigned calls_ = 0;
    double lumaPreference_ = 0;
    bool lumaStraighter_ = false;
    int forceLuma_ = -1;
    static constexpr int kFine = 1024;
    float linearFine_[kFine + 1];
    std::vector<double> residual_, absResidual_, sorted_;
    std::vector<int> inView_;  // per side: samples whose profile was inside the image
    std::vector<uint8_t> found_;  // per sample, last pass: 0 in view, no band; 1 band found; 2 out of view
    float linear_[256];
};

}  // namespace keystone::vision
