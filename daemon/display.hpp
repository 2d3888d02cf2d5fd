// Where the projector image goes. Every display owns the renderer that
// draws into its target (gl/renderer.hpp): the pipeline hands it what to
// show - the content, the pre-warp, the green frame - and never knows which
// display it is, nor whether the pixels are drawn by the GPU or the CPU.
//
//   headless       renders offscreen (GL surfaceless, else CPU); the image
//                  is read back only for a snapshot.
//   sim-projector  renders and reads back every frame: the image lights the
//                  simulated wall, so the simulated camera sees it (closed
//                  loop).
//   kms            renders straight into a GBM surface that DRM/KMS scans
//                  out (drivers/kms_display.hpp); page-flip events arrive on
//                  the daemon's loop.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>

#include "drivers/capture_path.hpp"
#include "gl/renderer.hpp"

namespace keystone::drivers {
class SimSource;
}

namespace keystone::daemon {

class EventLoop;
struct Config;

// What one output frame shows.
struct ProjectorFrame {
    cv::Mat content;              // BGR8, the content size
    uint64_t contentVersion = 0;  // changes whenever `content` does (a video frame, new content)
    // Capture content on a dma-buf path (daemon/capture_input.hpp): the
    // frame the renderer samples in place, `content` being a black stand-in
    // of the content size; or mapped and copied for a renderer that cannot
    // import it. nullptr for all other content.
    std::shared_ptr<const drivers::CapturedBuffer> buffer;
    // Content px -> projector px of `projectorSize` (CONVENTIONS.md's
    // prewarp); none: the content fitted inside the green frame, uncorrected.
    std::optional<Eigen::Matrix3d> prewarp;
    // The calibration's projector size; the display scales to its own size
    // where that differs (a KMS mode other than the calibrated one). Empty:
    // uncalibrated, the display's own size.
    cv::Size projectorSize;
    int greenFramePx = 0;
    // Surface mode: the non-planar map (CV_32FC1 pair, projector px ->
    // content px) drives the output instead of the homography; scaled to
    // the output's size where that differs. `mapVersion` changes with it.
    struct Map {
        cv::Mat mapX, mapY;
        // Several projectors: this output's blend mask (CV_32FC1, the map's
        // size, [0, 1]), uploaded with the map; empty: none.
        cv::Mat blend;
    };
    std::shared_ptr<const Map> map;
    uint64_t mapVersion = 0;
};

class Display {
public:
    virtual ~Display() = default;
    virtual std::string describe() const = 0;
    // Shows `frame` from now on. Device errors are the display's to log and
    // recover from: show() does not throw for them.
    virtual void show(const ProjectorFrame& frame) = 0;
    // The image last shown (BGR8, output size); empty when nothing is.
    virtual cv::Mat snapshot() = 0;
    // The GPU this display renders on, for capture content that shares
    // buffers with it (drivers/capture_path.hpp); by default none, with
    // the reason.
    virtual drivers::ContentGpu contentGpu() const;
};

// The homography the renderer gets for `frame` on an output of size `out`:
// the pre-warp, scaled from frame.projectorSize to `out` in the pixel-centre
// convention (x_out + 1/2 = s (x_proj + 1/2)), or the centred
// aspect-preserving fit inside the green frame when there is no pre-warp.
Eigen::Matrix3d outputHomography(const ProjectorFrame& frame, cv::Size out);

// Sets content (when its version changed or `fresh`: a captured dma-buf
// imported where the renderer can, else its pixels), homography or map and
// green frame on `renderer` for an output of size `out`. `uploadedMap`
// remembers the map version set (0: a homography), so a map is uploaded
// once; nullptr sets it every frame.
void applyFrame(gl::Renderer& renderer, const ProjectorFrame& frame, cv::Size out, uint64_t* uploadedVersion,
                bool fresh, uint64_t* uploadedMap = nullptr);

// The renderer the configuration asks for (display.renderer): "gl" (EGL
// surfaceless; throws std::runtime_error when unavailable), "cpu", or
// "auto" (GL, else the CPU with one log line saying why).
std::unique_ptr<gl::Renderer> makeOffscreenRenderer(const std::string& choice);

// The display of config.display. `sim` is the simulated rig when the camera
// is one. Throws std::runtime_error when the display cannot exist at all in
// this build or configuration; a KMS device that is absent or busy is not
// such a failure (it is retried).
std::unique_ptr<Display> makeDisplay(const Config& config, EventLoop& loop, drivers::SimSource* sim,
                                     cv::Size projectorSize);

// Renders offscreen and keeps the pixels to itself until a snapshot.
class HeadlessDisplay final : public Display {
public:
    HeadlessDisplay(std::unique_ptr<gl::Renderer> renderer, cv::Size size);
    std::string describe() const override;
    void show(const ProjectorFrame& frame) override;
    cv::Mat snapshot() override;

private:
    std::unique_ptr<gl::Renderer> renderer_;
    cv::Size size_;
    uint64_t uploaded_ = 0;
    uint64_t uploadedMap_ = 0;
    bool drawn_ = false;
};

// The simulated projector: what it shows lights the simulated wall.
class SimProjectorDisplay final : public Display {
public:
    SimProjectorDisplay(std::unique_ptr<gl::Renderer> renderer, drivers::SimSource& source);
    std::string describe() const override;
    void show(const ProjectorFrame& frame) override;
    cv::Mat snapshot() override { return last_; }

private:
    std::unique_ptr<gl::Renderer> renderer_;
    drivers::SimSource& source_;
    cv::Size size_;
    uint64_t uploaded_ = 0;
    uint64_t uploadedMap_ = 0;
    cv::Mat last_;
};

}  // namespace keystone::daemon
