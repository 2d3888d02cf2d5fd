// The virtual projector-camera rig: renders what the camera of a
// projector-camera pair sees when the projector shows an image onto a
// surface. Deterministic for a given seed.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>

#include "sim/camera_effects.hpp"
#include "sim/dlp.hpp"
#include "sim/room.hpp"
#include "vision/camera.hpp"

namespace keystone::sim {

// Rigid transform from the wall's own frame to the camera frame:
// X_c = R * X_w + t. The wall's frame has x right, y down along the wall and
// z into the wall (away from the viewer); the wall's nominal plane is z_w = 0.
struct Pose {
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    Eigen::Vector3d t = Eigen::Vector3d(0, 0, 2);

    Eigen::Vector3d toCamera(const Eigen::Vector3d& X_w) const { return R * X_w + t; }
    Eigen::Vector3d toWall(const Eigen::Vector3d& X_c) const { return R.transpose() * (X_c - t); }
};

// The surface's shape, in the wall frame.
class Surface {
public:
    virtual ~Surface() = default;
    // Nearest intersection in front (s > 0) of the ray origin + s * dir
    // (wall frame, dir unit). Returns the wall-frame point, or nullopt.
    virtual std::optional<Eigen::Vector3d> intersect(const Eigen::Vector3d& origin,
                                                     const Eigen::Vector3d& dir) const = 0;
    // The surface is the plane z_w = 0 (then Rig::truthPlane is meaningful).
    virtual bool isPlanar() const { return false; }
};

std::unique_ptr<Surface> makePlaneSurface();
// Vertical concave cylinder (axis along the wall's y), radius metres; the
// surface passes through the wall origin and bends towards the viewer.
std::unique_ptr<Surface> makeCylinderSurface(double radius);
// z_w = amplitude * sin(2 pi x / period_x) * sin(2 pi y / period_y).
std::unique_ptr<Surface> makeHeightFieldSurface(double amplitude, double periodX, double periodY);

// What the wall looks like (its albedo, linear light, 0..1, per channel).
struct WallLook {
    cv::Vec3d base{0.75, 0.74, 0.72};  // BGR albedo of the paint
    double textureContrast = 0.04;     // low-contrast fractal texture amplitude
    bool pictureFrame = true;          // a dark picture frame on the wall
    bool doorEdge = true;              // a door edge: a long straight dark line
    // A card of known size (calibration): bright, matte, held in front of
    // the wall. Its pose is given in the wall frame; it is drawn when
    // cardSize > 0 (width, height in metres, corners at (+-w/2, +-h/2, 0) in
    // the card's own frame).
    Eigen::Vector2d cardSize = Eigen::Vector2d::Zero();
    Pose cardPose;        // card frame -> wall frame
    // A card that moves (held by hand): its pose at any time, seconds, card
    // frame -> wall frame; when set it replaces cardPose, and the exposure's
    // time samples see it move (motion blur).
    std::function<Pose(double)> cardMotion;
    double cardAlbedo = 0.9;
    // A checkerboard printed on the card (camera calibration): squares of
    // cardSquare metres, cardChecker.width x .height of them, centred on
    // the card, the top-left one dark; (0, 0): a plain card.
    cv::Size cardChecker{0, 0};
    double cardSquare = 0.0;
    double cardInkAlbedo = 0.05;
    double wallAlbedoScale = 1.0;  // scales the wall (paint and fixtures, not the card); a dark background for calibration
    uint64_t seed = 1;             // texture seed
    // The room (sim/room.hpp), all off by default.
    WallPattern pattern = WallPattern::Plain;  // what the paint is replaced by
    // A green poster on the wall (wall frame: left, top, right, bottom,
    // metres), straddling where the picture's right side falls at 2 m.
    bool greenPoster = false;
    Eigen::Vector4d posterRect{0.62, -0.42, 1.02, 0.12};
    cv::Vec3f posterAlbedo{0.10f, 0.55f, 0.16f};  // BGR: a saturated green print
    Occluder hand;
    WallEdge edge;
};

// Light and sensor.
struct RigOptics {
    double ambient = 0.08;         // ambient light on the wall (linear)
    double projectorGain = 0.9;    // projector light at full white (linear)
    double gamma = 2.2;            // projector and camera transfer
    double vignetting = 0.25;      // projector brightness drop at the image corners (fraction)
    double defocusSigmaPx = 0.6;   // projector defocus, in projector pixels
    double blurSigmaPx = 0.5;      // camera optical blur, camera pixels
    double noiseSigma = 2.0;       // sensor noise, grey levels (8-bit)
    int supersample = 2;           // rays per camera pixel side (anti-aliasing)
    // Time (all zero: an instant, a global shutter). Each row integrates
    // over exposureMs; row y starts (y - (H - 1) / 2) * readoutMs / (H - 1)
    // after the middle row, so the frame's time, and its truth, is the middle
    // row's mid-exposure. The wall moves during the exposure (motion blur,
    // timeSamples poses, rounded up to a multiple of supersample^2) and
    // between rows (rolling shutter).
    double exposureMs = 0;
    double readoutMs = 0;
    int timeSamples = 8;
    DlpSequence dlp;                // the projector's colour sequence (sim/dlp.hpp)
    ProjectorLight projectorLight;  // black level, primaries
    SensorModel sensor;             // sensor and ISP after the lens (sim/camera_effects.hpp)
};

// One exposure: when, and how the wall moves around it.
struct Shot {
    double time = 0;                     // the middle row's mid-exposure, seconds
    Pose pose;                           // the wall at `time`
    std::function<Pose(double)> poseAt;  // the wall at any time; empty: `pose` throughout
};

class Rig {
public:
    Rig(vision::ProCamPair pair, std::shared_ptr<const Surface> surface, WallLook look, RigOptics optics);

    const vision::ProCamPair& pair() const { return pair_; }
    const RigOptics& optics() const { return optics_; }
    const Surface& surface() const { return *surface_; }
    const WallLook& look() const { return look_; }

    // The camera frame (8-bit BGR, camera size) for a projector image
    // (8-bit BGR, projector size) and the wall pose; `seed` drives the noise.
    cv::Mat render(const cv::Mat& projectorImage, const Pose& wall, uint64_t seed) const;
    // The same for an exposure over time (motion blur, rolling shutter, the
    // DLP sequence, drifting camera controls).
    cv::Mat render(const cv::Mat& projectorImage, const Shot& shot, uint64_t seed) const;
    // The linear light on the sensor (CV_32FC3) before blur and the sensor.
    cv::Mat renderLinear(const cv::Mat& projectorImage, const Shot& shot) const;

    // Copies with one part changed (and their own render cache).
    Rig withPair(vision::ProCamPair pair) const { return Rig(std::move(pair), surface_, look_, optics_); }
    Rig withLook(const WallLook& look) const { return Rig(pair_, surface_, look, optics_); }
    Rig withOptics(const RigOptics& optics) const { return Rig(pair_, surface_, look_, optics); }

    // Ground truth for a planar surface: the wall plane in the camera frame.
    vision::Plane truthPlane(const Pose& wall) const;
    // Where projector pixel xp lands on the surface, in distorted camera
    // pixels (exact ray casting, works for any surface). nullopt on a miss.
    std::optional<Eigen::Vector2d> projectorToCamera(const Eigen::Vector2d& xp, const Pose& wall) const;

private:
    // What render() needs that depends on the rig only (the camera's ray
    // table, the wall texture, the vignetting map), built on the first render
    // and shared by copies of the rig.
    struct RenderCache;
    const RenderCache& renderCache() const;

    vision::ProCamPair pair_;
    std::shared_ptr<const Surface> surface_;
    WallLook look_;
    RigOptics optics_;
    std::shared_ptr<RenderCache> cache_;
};

// The projector pair of the simulated board: camera `width` x `height`
// (640x480 or 320x240: intrinsics scale with the size), projector 854x480,
// the projector 6 cm to the right of the camera, slightly toed in, mild
// barrel distortion on the camera.
vision::ProCamPair defaultPair(int cameraWidth = 640, int cameraHeight = 480);

// The projector image the daemon shows: `content` (any size, BGR8) warped
// into the projector image by `prewarp` (content px -> projector px; the
// identity-like fit when not given: content scaled to fill the inside of the
// frame, keeping its aspect ratio, centred), black elsewhere, and a pure-green border `greenFramePx` wide at
// the projector image's outer edge.
cv::Mat composeProjectorImage(const cv::Mat& content, int projectorWidth, int projectorHeight, int greenFramePx,
                              const std::optional<Eigen::Matrix3d>& prewarp = std::nullopt);

}  // namespace keystone::sim
