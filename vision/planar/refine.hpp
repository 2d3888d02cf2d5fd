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
    double minStep = 0.05;       // linear-light green excess step an edge needs (0..1)
    double maxAlbedoChange = 0.25;  // of R+B across the edge, relative
    double maxPlateauVariation = 0.3;  // of the step, on either side of the edge
    double gamma = 2.2;          // camera transfer curve
    double huberPx = 0.4;
    double minOutlierCutPx = 0.15;  // the MAD outlier cut never goes below this
    int iterations = 6;
};

struct RefineResult {
    bool ok = false;
    PlaneState state;
    int points = 0;       // observed edge points used
    int inliers = 0;      // within 1 px of the fit
    double rmsPx = 0;     // of the inliers
    double fraction = 0;  // inliers / points sampled
};

class EdgeRefiner {
public:
    EdgeRefiner(const ProCamPair& pair, RefineConfig config);

    RefineResult refine(const cv::Mat& bgr, const PlaneState& initial);

private:
    struct Observation {
        Eigen::Vector2d point;  // undistorted camera pixels
        int side;
    };

    // Finds the edge along the predicted sides; returns the number found.
    int observe(const cv::Mat& bgr, const PlaneState& state, double searchPx);
    bool fit(PlaneState* state, int iterations);
    // Drops the points that do not lie on a straight line with the rest of
    // their side.
    void rejectOffLine();
    // Linear-light (green excess, (R + B) / 2) at a sub-pixel position,
    // NaN outside the image.
    Eigen::Vector2d sample(const cv::Mat& bgr, double x, double y) const;

    ProCamPair pair_;
    RefineConfig config_;
    std::array<Eigen::Vector3d, 4> sideLines_;  // projector image's outer sides, homogeneous lines
    std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> samples_;  // projector point, outward normal
    std::vector<int> sampleSide_;
    std::vector<Observation> observations_;
    std::vector<double> profile_;
    std::vector<double> albedo_;
    float linear_[256];
};

}  // namespace keystone::vision
