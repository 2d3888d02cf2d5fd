// Surface mode: the non-planar correction in the daemon. A stored warp map
// (vision/surface/warp_map.hpp, MAP.yml in the state directory) drives the
// renderer's map warp instead of the tracker's homography; `calibrate
// surface` projects the checkerboard, takes the viewer camera's photograph
// (a passed file, or on the simulated rig a rendered capture of a curved
// screen), detects the board, fits the mapping and stores the new map.
// Without a viewer camera, `calibrate surface --triangulate` takes the board
// camera's own frame of the projected board instead, triangulates the
// corners on the surface with the calibrated pair and fits the map for a
// virtual viewer on the surface's axis (daemon/surface_triangulate.cpp).
//
// What runs on the worker (reading and decoding the photograph, rendering
// it, detection, the fit, the atomic write) is here as plain functions of
// values, so it touches nothing of the loop's; daemon/surface_commands.cpp
// ties them to the daemon.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "daemon/display.hpp"
#include "daemon/event_loop.hpp"
#include "drivers/unique_fd.hpp"
#include "vision/camera.hpp"
#include "vision/surface/checkerboard.hpp"

namespace keystone::daemon {

// A surface map in use.
struct SurfaceMap {
    std::shared_ptr<const ProjectorFrame::Map> map;  // projector size
    cv::Rect2d targetRect;                           // viewer camera px
    cv::Size content;
    double rmsCameraPx = 0, rmsProjectorPx = 0;      // the fit's error at the corners
    // Whose view the map is right for: "viewer_camera" (a photograph from
    // where the audience is) or "triangulated" (a virtual viewer
    // viewerDistanceM from the surface on its axis; the rays met within
    // rmsGapMm at the corners).
    std::string view = "viewer_camera";
    double viewerDistanceM = 0, rmsGapMm = 0;
    std::string path;                                // where it is stored
    uint64_t version = 0;                            // ProjectorFrame::mapVersion
};

struct BoardCapture;

// The daemon's surface state (loop side).
struct SurfaceState {
    bool mode = false;  // surface mode (else planar)
    std::optional<SurfaceMap> map;
    std::string problem;  // why the stored map is not in use, for status
    // While a calibration runs: the pattern on the display, and which
    // projector shows it (the other shows black).
    std::shared_ptr<const vision::surface::CheckerboardPattern> pattern;
    int lit = 0;
    // The running calibration: its number (a worker job's completion for
    // another, aborted one is dropped), the client waiting for its reply,
    // and whether its fit is being stored (too late to abort: the map may
    // be written already).
    uint64_t calibration = 0;
    uint64_t client = 0;
    bool storing = false;
    uint64_t nextVersion = 1;
    // [surface] projectors = 2: the second projector's output and map. With
    // two projectors surface mode needs both maps, made by one calibration.
    std::unique_ptr<Display> second;
    std::optional<SurfaceMap> secondMap;
    cv::Mat dark;          // black, the projector's size: the projector not showing the board
    cv::Mat secondShown;   // the image last handed to the second output
    std::shared_ptr<const drivers::CapturedBuffer> secondBuffer;  // or the captured buffer
    uint64_t secondContentVersion = 0, secondShownMap = ~uint64_t{0};
    // A triangulated calibration waiting for the board camera's frame of the
    // board, and the timer that gives up on it.
    std::shared_ptr<BoardCapture> board;
    Source boardTimer;
};

// Where the second projector's map is stored beside `path`: its name with
// ".1" before the extension (surface_map.yml -> surface_map.1.yml).
std::string secondMapPath(const std::string& path);

// Parses a stored map's text (CONVENTIONS.md MAP.yml plus the fit's
// figures). Throws std::runtime_error naming `origin` and the key.
SurfaceMap parseSurfaceMap(const std::string& yaml, const std::string& origin);

// status's "surface" object.
nlohmann::json surfaceMapJson(const SurfaceMap& m);

// A surface calibration's inputs, by value for the worker.
struct SurfaceCalibration {
    std::shared_ptr<const vision::surface::CheckerboardPattern> pattern;
    int projectors = 1;  // 2: both show the board in turn, and are fitted together
    int lit = 0;         // the projector showing the board for this capture
    cv::Size content;
    double maxRmsPx = 1.0;
    bool extend = true;  // [surface] extend
    // The photograph: a passed descriptor, else a path, else (neither)
    // rendered by the simulated viewer camera.
    std::shared_ptr<drivers::UniqueFd> fd;
    std::string path;
    std::string camera;  // else the viewer camera to capture from (V4L2 node or libcamera id)
    std::string label;  // the photograph's name, for messages
    uint64_t seed = 1;
    std::string mapPath;  // where the map is stored (the second's: secondMapPath)
    // Triangulated: the board camera's frame instead of a photograph, the
    // calibrated pair, and the virtual viewer's distance from the surface.
    bool triangulate = false;
    std::shared_ptr<const vision::ProCamPair> pair;
    double viewerDistanceM = 2.5;
};

// The virtual viewer of a triangulated calibration, in the board camera's
// frame (X_viewer = R (X_camera - centre), pixels by K, no distortion).
struct SurfaceViewer {
    Eigen::Matrix3d K = Eigen::Matrix3d::Identity(), R = Eigen::Matrix3d::Identity();
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    double distanceM = 0;
    double rmsGapMm = 0;    // how far apart the two rays passed at the corners, RMS
    size_t boardCorners = 0;
};

// The virtual viewer's image: the seed's viewer camera size, so the fit's
// figures (its pixels) read like a viewer camera's.
inline const cv::Size kVirtualViewerSize{1024, 768};
// The worst RMS gap between the camera's and the projector's rays at the
// corners that is taken for a calibration that still describes the board.
inline constexpr double kMaxRayGapMm = 10.0;

// Stage one: the photograph, read or rendered, and the board found in it.
struct SurfaceDetected {
    std::string error;  // empty: found
    cv::Size camera;
    std::vector<cv::Point2d> corners;
    double ms = 0;
    std::optional<SurfaceViewer> viewer;  // triangulated: the corners are the virtual viewer's
};
SurfaceDetected captureAndDetect(const SurfaceCalibration& c);

// Stage one of a triangulated calibration: the board found in the board
// camera's `frame`, its corners triangulated with `c.pair`, the virtual
// viewer placed on the surface's axis and the corners as it sees them.
SurfaceDetected triangulateBoard(const SurfaceCalibration& c, const cv::Mat& frame);

// A triangulated calibration between the command and the board camera's
// frame (loop side): frames still to let pass, tries left, and whether one
// is being detected on the worker.
struct BoardCapture {
    SurfaceCalibration calibration;
    uint64_t client = 0;
    int settle = 0;
    int tries = 3;
    bool detecting = false;
    std::string lastError;
};

// Stage two: the fit of every projector's corners (`detected`, one per
// projector), refused when too poor, and the maps stored atomically (the
// second's first, so a first map never names a second from another fit).
struct SurfaceStored {
    std::string error;  // empty: stored
    std::optional<SurfaceMap> map, secondMap;
    nlohmann::json figures;  // for the reply
    double ms = 0;
};
SurfaceStored fitAndStore(const SurfaceCalibration& c, const std::vector<SurfaceDetected>& detected);

// One photograph from the viewer camera `camera` (a V4L2 node "/dev/..." or
// a libcamera camera id), asked for at `size` (the driver picks the nearest):
// the last frame after `settleSeconds` of auto-exposure, at least the third.
// Throws std::runtime_error naming the camera and why (absent, busy, no
// frames within `timeoutSeconds`). Blocks: for the worker.
cv::Mat captureViewerCamera(const std::string& camera, cv::Size size, double settleSeconds = 1.0,
                            double timeoutSeconds = 10.0);

// The simulated viewer camera's photograph (sim::viewerRigScene) of the
// projectors' images (an empty Mat: black).
cv::Mat renderSimulatedViewerCapture(const std::vector<cv::Mat>& projectorImages, uint64_t seed);

}  // namespace keystone::daemon
