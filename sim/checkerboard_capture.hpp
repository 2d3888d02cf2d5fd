// A viewer camera looking at the light of one or more projectors on a
// surface (plane, concave cylinder, curtain), for the non-planar correction:
// renders the camera's capture of given projector images and gives the
// truth, where the camera sees a projector pixel.
//
// The light model, per camera sub-ray: the ray hits the surface; each
// projector lights the hit with its image (decoded to linear light), blurred
// by a defocus that grows with the distance from the projector's focus
// plane, times its hot spot (bright centre, dim corners), its gain and the
// cosine of incidence over the squared distance (relative to the focus
// distance); the room adds ambient light and a window's daylight gradient
// across the camera image. The light is summed in linear units, times the
// surface's albedo, then the camera's vignetting, optical blur, tone curve
// and sensor noise.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "sim/rig.hpp"
#include "vision/camera.hpp"

namespace keystone::sim {

// Curtain: vertical folds, z_w = amplitude * sin(2 pi x / period).
std::unique_ptr<Surface> makeCurtainSurface(double amplitude, double period);

struct CaptureProjector {
    vision::ProjectorModel model;                     // size and intrinsics
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // viewer camera -> projector rotation
    Eigen::Vector3d t = Eigen::Vector3d::Zero();      // viewer camera -> projector translation, metres
    double gain = 0.9;            // light at full white, at the focus distance, linear
    double hotSpot = 0.3;         // brightness drop from the centre to the image corners (fraction)
    double focusDistance = 2.0;   // metres along the projector's axis where it is sharpest
    double defocusSigmaPx = 0.6;  // blur at the focus distance, projector px
    // Extra blur per dioptre away from focus: sigma += k |1/z - 1/focus|.
    double defocusPerDioptre = 8.0;
};

struct CaptureScene {
    vision::CameraModel camera;  // the viewer camera (its lens distortion is applied)
    std::shared_ptr<const Surface> surface;
    Pose surfacePose;  // surface (wall) frame -> viewer camera frame
    std::vector<CaptureProjector> projectors;
    double albedo = 0.8;           // matte surface, grey
    double ambient = 0.03;         // room light on the surface, linear
    double daylight = 0.0;         // extra light at the window side (linear, at the image's left edge)
    double daylightFalloff = 1.0;  // fraction of the image width over which the daylight fades
    double vignetting = 0.2;       // camera brightness drop at the image corners (fraction)
    double exposure = 1.0;         // linear scale before the tone curve
    double gamma = 2.2;            // projector decode and camera encode
    double blurSigmaPx = 0.5;      // camera optics
    double noiseSigma = 1.5;       // sensor noise, grey levels
    int supersample = 2;           // rays per camera pixel side
};

// A default scene: a 1024x768 viewer camera (mild barrel distortion unless
// `distortion` is false) 2 m from the surface, one 1024x768 projector just
// above the camera, aimed at the surface's centre.
CaptureScene defaultCaptureScene(std::shared_ptr<const Surface> surface, cv::Size camera = {1024, 768},
                                 bool distortion = true);
// A projector at `offset` (metres, viewer camera frame) aimed at the wall
// point `target` (wall frame), `throwRatio` = distance / image width.
CaptureProjector aimedProjector(const CaptureScene& scene, cv::Size size, const Eigen::Vector3d& offset,
                                const Eigen::Vector3d& target, double throwRatio = 1.4);

class CheckerboardCapture {
public:
    explicit CheckerboardCapture(CaptureScene scene);

    const CaptureScene& scene() const { return scene_; }

    // The camera's 8-bit BGR capture for one image per projector (8-bit
    // BGR, each its projector's size; an empty Mat is a projector showing
    // black). `seed` drives the noise.
    cv::Mat render(const std::vector<cv::Mat>& projectorImages, uint64_t seed) const;

    // Where the camera sees projector `index`'s pixel xp (distorted camera
    // px): the projector ray's first hit on the surface, projected into the
    // camera; nullopt when the ray misses, the hit is outside the image or
    // hidden from the camera by the surface itself.
    std::optional<Eigen::Vector2d> projectorToCamera(size_t index, const Eigen::Vector2d& xp) const;
    // The same for a list of points (e.g. a pattern's corners).
    std::vector<std::optional<cv::Point2d>> projectorToCamera(size_t index, const std::vector<cv::Point2d>& xp) const;

private:
    struct Cache;
    CaptureScene scene_;
    std::shared_ptr<const Cache> cache_;
};

}  // namespace keystone::sim
