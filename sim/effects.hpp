// Named effects and geometry knobs of a scenario, as `keystone-tool sim
// --effects` and the envelope sweep name them: "name[=value],...", e.g.
// "jpeg=70,ae=drift,readout=28,frame_px=3". Presets expand to several
// effects ("webcam", "picam", "dlp_short"); a later item overrides an earlier.
//
// Geometry knobs set the pair and the trajectory and are applied when the
// scenario is made (makeScenario with ScenarioOptions::effects); the others
// can also be applied to a made scenario (applyEffects).
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "vision/camera.hpp"

namespace keystone::sim {

struct Scenario;

struct Geometry {
    std::optional<int> cameraWidth, cameraHeight;  // size=WxH
    std::optional<double> hfovDeg;                 // fov=DEG: camera's horizontal field of view
    std::optional<double> k1, k2;                  // k1=, k2=: radial distortion
    std::optional<double> offsetPercent;           // offset=PCT: projector's vertical lens offset, 0 centred .. 100
    std::optional<double> baselineM;               // baseline=M: camera-projector distance
    std::optional<double> cameraTurnDeg;           // turn=DEG: camera turned right of the projector (frame off its view)
    std::optional<double> distanceM;               // distance=M: the trajectory's mean distance to the wall
    std::optional<double> yawDeg, pitchDeg;        // yaw=, pitch=: the trajectory's mean angles to the wall
    std::optional<double> frameCameraPx;           // frame_px=N: green frame width in camera pixels (nominal)
    std::optional<int> greenFramePx;               // green_px=N: green frame width in projector pixels
    // knock_yaw=, knock_pitch=, knock_roll= (DEG) and knock_x=, knock_y=,
    // knock_z= (MM): the camera knocked on its mount after the board was
    // calibrated. The rig's true pair is turned and shifted
    // (vision::turnCamera); the calibration it writes and gives the daemon
    // is the board's as calibrated.
    Eigen::Vector3d knockDeg = Eigen::Vector3d::Zero();  // about the camera's x (pitch up), y (yaw right), z (roll)
    Eigen::Vector3d knockMm = Eigen::Vector3d::Zero();   // the camera's centre moved, camera frame
    bool knocked() const { return !knockDeg.isZero() || !knockMm.isZero(); }

    bool changesPair() const { return cameraWidth || hfovDeg || k1 || k2 || offsetPercent || baselineM || cameraTurnDeg; }
};

struct EffectList {
    Geometry geometry;
    std::vector<std::pair<std::string, std::string>> effects;  // the rest, in order, presets expanded
};

// Throws std::invalid_argument naming the item on an unknown name or bad value.
EffectList parseEffects(const std::string& spec);

// The board's pair (defaultPair) with the knobs applied: intrinsics for the
// field of view (square pixels), distortion, the projector's principal point
// for the offset (the camera tilted to look at the picture's middle), the
// baseline (toe-in crossing the views at 1.7 m), the camera's turn.
vision::ProCamPair makePair(int cameraWidth, int cameraHeight, const Geometry& geometry);

// Applies non-geometry effects (throws std::invalid_argument on a geometry
// knob: those need makeScenario).
void applyEffects(Scenario& scene, const std::vector<std::pair<std::string, std::string>>& effects);
void applyEffects(Scenario& scene, const std::string& spec);

// One line per name, for --help.
std::string effectsHelp();

}  // namespace keystone::sim
