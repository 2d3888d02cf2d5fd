// keystoned's configuration file (TOML): what camera, display and content
// to use, where the socket and the state live. Every key has a default, so
// an empty file is a valid configuration of the simulated rig.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

#include "daemon/protocol.hpp"
#include "drivers/camera_controls.hpp"
#include "drivers/sim_source.hpp"
#include "vision/planar/tracker.hpp"

namespace keystone::daemon {

// A bad configuration. what() reads "FILE:LINE: KEY: reason" (line and key
// left out when unknown, e.g. a file that cannot be read).
class ConfigError : public std::runtime_error {
public:
    ConfigError(std::string file, int line, std::string key, const std::string& reason);
    const std::string& file() const { return file_; }
    int line() const { return line_; }
    const std::string& key() const { return key_; }

private:
    std::string file_;
    int line_;
    std::string key_;
};

enum class CameraKind { Sim, V4L2, Replay, Libcamera };
enum class DisplayKind { Headless, SimProjector, Kms };
const char* toString(CameraKind k);
const char* toString(DisplayKind k);

struct Config {
    std::string path;  // the file it came from, for messages

    // [daemon]
    std::string stateDirectory;  // empty: $STATE_DIRECTORY, else /var/lib/keystoned
    std::string socketPath;      // empty: $RUNTIME_DIRECTORY/control.sock, else /run/keystoned/control.sock
    std::string controlGroup = "keystone";  // may send mutating commands (with root and our own user)
    int maxClients = 16;
    int maxClientsPerUid = 8;      // connections of one uid (root and the daemon's user aside)
    double idleTimeoutSec = 60;    // a connection silent this long is closed; 0: never
    int workerQueue = 16;          // file jobs waiting for the worker before `busy`
    bool watchdog = true;

    // [camera]
    CameraKind camera = CameraKind::Sim;
    std::string device = "/dev/video0";   // v4l2
    std::string pixelFormat = "auto";     // v4l2: auto, yuyv, nv12, grey, mjpeg; libcamera: auto, nv12, yuv420, yuyv
    std::string cameraId;                 // libcamera: the camera's id; empty: the first
    std::string replayDir;                // replay
    int cameraWidth = 640;
    int cameraHeight = 480;
    double frameRate = 30;
    std::string calibration = "calibration.yml";  // relative to the state directory
    // v4l2, libcamera: [camera.controls] by v4l2-ctl's names, settle_s,
    // projector_refresh_hz (drivers/camera_controls.hpp).
    drivers::CameraControls controls;

    // [sim]
    std::string scenario = "still";
    int simFrames = 0;  // 0: the scenario's own length
    bool simLoop = true;
    double simNoise = 2.0;
    uint64_t simSeed = 1;
    std::string simEffects;  // the scenario's effects and knobs (sim/effects.hpp), e.g. "knock_yaw=0.3"
    // realtime: the simulated camera keeps the wall clock and ticks the
    // daemon could not process are dropped, as a real camera's would be;
    // lockstep: the simulated world waits for the daemon, one frame per
    // frame processed (for tests whose figures must not depend on the
    // host's speed or load).
    bool simLockstep = false;

    // [display]
    DisplayKind display = DisplayKind::Headless;
    std::string renderer = "auto";  // auto (GL, else CPU), gl, cpu; kms always renders with GL
    std::string displayCard;        // kms: "card1" or "/dev/dri/card1"; empty: the first with a display
    std::string displayConnector;   // kms: "HDMI-A-1"; empty: the first connected
    std::string displayMode;        // kms: "1920x1080" or "1920x1080@60"; empty: the preferred mode
    std::string displayPlane = "primary";  // kms: primary or overlay

    // [content]
    ContentSpec content{ContentKind::Pattern, "checkerboard"};
    int contentWidth = 1280;
    int contentHeight = 720;
    int greenFramePx = 12;

    // [tracker]
    vision::FilterScalar filter = vision::FilterScalar::Float;

    // [surface] (daemon/surface_mode.hpp)
    bool surfaceMode = false;               // mode = "surface": the stored map drives the output
    std::string surfaceMap = "surface_map.yml";  // relative to the state directory
    int surfaceInnerCols = 16;              // the projected board's inner corners
    int surfaceInnerRows = 9;
    double surfaceMaxRmsPx = 1.0;           // a fit worse than this (camera px) is refused
    double surfaceViewerDistanceM = 2.5;    // calibrate surface --triangulate: the virtual viewer's distance
    bool surfaceExtend = true;              // one projector: beyond the corner grid where the fit holds there
    // Two projectors, two outputs of this board: the second is headless
    // (simulated rig, tests) or, with display kind = "kms", the connector
    // below on the same card. One calibration fits and blends both.
    int surfaceProjectors = 1;
    std::string surfaceSecondConnector;     // kms: the second projector's connector ("HDMI-A-2")

    // [calibration] (the live calibrations, daemon/live_calibration.hpp)
    int calibrationSettleFrames = 2;     // camera frames between a pattern change and one that shows it
    double calibrationMaxErrorPx = 1.0;  // a result worse than this (held-out / reprojection, px) is refused
};

// Parses TOML text; `path` names the file in errors. Unknown tables and
// keys are errors (a misspelt key silently ignored is worse).
Config parseConfig(const std::string& text, const std::string& path);
// Reads and parses a file. Throws ConfigError.
Config loadConfig(const std::string& path);
// The simulated rig a configuration describes ([camera] size, [sim]).
drivers::SimSourceOptions simSourceOptions(const Config& config);

// The directories and files the configuration resolves to at run time.
std::string stateDirectory(const Config& config);
std::string socketPath(const Config& config);
// `name` inside the state directory unless it is absolute.
std::string statePath(const Config& config, const std::string& name);

}  // namespace keystone::daemon
