// Named simulated sessions: a rig, a hand-held trajectory, content, and the
// ground truth per frame; and the writer of replay scene directories
// (CONVENTIONS.md).
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "sim/rig.hpp"

namespace keystone::sim {

struct ScenarioOptions {
    int cameraWidth = 640;
    int cameraHeight = 480;
    int frames = 60;            // 0: the scenario's own length
    double noiseSigma = 2.0;    // grey levels
    uint64_t seed = 1;
    // Named effects and geometry knobs, "name[=value],..." (sim/effects.hpp):
    // applied by makeScenario; empty: none.
    std::string effects;
};

struct Scenario {
    std::string name;
    Rig rig;
    std::vector<Pose> wallPoses;  // one per frame
    double frameRate = 30.0;
    int greenFramePx = 12;
    cv::Mat content;              // BGR8, content_width x content_height
    uint64_t seed = 1;
    // The wall's pose at any time, seconds (motion blur and the rolling
    // shutter sample it around each frame); empty: interpolated between
    // wallPoses.
    std::function<Pose(double)> trajectory;
    // When each frame was captured (its middle row's mid-exposure, where its
    // truth is), and the timestamp the camera reported for it; empty: frame
    // i at i / frameRate for both. Dropped frames and timestamp jitter are
    // set by setCaptureTiming.
    std::vector<double> frameTimes;
    std::vector<double> timestamps;
    std::string effects;  // the effects applied, as given (written to scene.yml)
    // The calibration the board has (written to calibration.yml, given to
    // the daemon); empty: the rig's own pair. It differs from the rig's
    // when the camera was knocked since (the knock_* knobs).
    std::optional<vision::ProCamPair> calibration;
    const vision::ProCamPair& calibrationPair() const { return calibration ? *calibration : rig.pair(); }

    int frameCount() const { return static_cast<int>(wallPoses.size()); }
    double frameTime(int i) const;
    double timestamp(int i) const;
    Pose poseAt(double time) const;
    // Camera frame i, open loop: the projector shows the content unwarped
    // inside the green frame.
    cv::Mat renderFrame(int i) const;
    // Camera frame i for a given projector image (closed loop).
    cv::Mat renderFrame(int i, const cv::Mat& projectorImage) const;
    vision::Plane truthPlane(int i) const { return rig.truthPlane(wallPoses[static_cast<size_t>(i)]); }
};

// Scenario names: "still" (fixed tilted wall), "sweep" (slow pan and tilt),
// "distance" (moving towards and away from the wall), "tremor" (hand-held
// 8-12 Hz tremor on a slow drift), "pan" (fast pans), "handheld" (all of the
// above), "cylinder" and "heightfield" (non-planar walls, slow sweep),
// "hold" (held towards the wall at 2 m, 15 degrees yaw, 5 pitch, with tremor
// and a slow drift: the operating envelope's base, its distance and angles
// set by the geometry knobs), "card" (the rig still before a dark wall, a
// white card held at 12 poses in the projection: the projector-camera
// calibration session of sim/card_session.hpp), "graycode" (the same, a
// printed checkerboard held 1.6 s at each of those poses: the Gray code
// calibration), "board" (the same rig, a
// printed checkerboard held by hand in front of the camera at 14 poses: the
// camera calibration session of sim/card_session.hpp), "screen" (the rig still
// on a table 2.2 m before a plain concave screen, a cylinder of r = 1.6 m: the
// triangulated surface calibration).
// Throws std::invalid_argument for an unknown name.
Scenario makeScenario(const std::string& name, const ScenarioOptions& options);

// Frames captured at the frame rate's ticks, a `dropFraction` of the ticks
// lost (the next frame is a later moment), and the reported timestamps off
// by Gaussian jitter of `jitterMs`; the poses (the truth) follow the capture
// times. Needs the scenario's trajectory.
void setCaptureTiming(Scenario& scene, double dropFraction, double jitterMs, uint64_t seed);
// The tracking scenarios (every name but the calibration sessions).
std::vector<std::string> scenarioNames();
// The calibration sessions ("card", "graycode", "board", "screen"): not wall tracking, so the tracking
// suites that loop over scenarioNames() leave them out.
std::vector<std::string> calibrationScenarioNames();

// Writes DIR/calibration.yml, DIR/scene.yml, DIR/frames/NNNNNN.png and
// DIR/truth.jsonl (one JSON object per frame: "frame", "plane" {"n","d"}
// when planar, "H_cam_proj" (9 numbers) when planar, "proj_corners_cam":
// the projector image's outer corners (-0.5,-0.5), (W-0.5,-0.5),
// (W-0.5,H-0.5), (-0.5,H-0.5) in distorted camera pixels by ray casting).
// Throws std::runtime_error naming the path on a write failure.
void writeScene(const Scenario& scenario, const std::string& dir);

}  // namespace keystone::sim
