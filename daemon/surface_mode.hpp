// Surface mode: the non-planar correction in the daemon. A stored warp map
// (vision/surface/warp_map.hpp, MAP.yml in the state directory) drives the
// renderer's map warp instead of the tracker's homography; `calibrate
// surface` projects the checkerboard, takes the viewer camera's photograph
// (a passed file, or on the simulated rig a rendered capture of a curved
// screen), detects the board, fits the mapping and stores the new map.
//
// What runs on the worker (reading and decoding the photograph, rendering
// it, detection, the fit, the atomic write) is here as plain functions of
// values, so it touches nothing of the loop's; daemon/surface_commands.cpp
// ties them to the daemon.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "daemon/display.hpp"
#include "drivers/unique_fd.hpp"
#include "vision/surface/checkerboard.hpp"

namespace keystone::daemon {

// A surface map in use.
struct SurfaceMap {
    std::shared_ptr<const ProjectorFrame::Map> map;  // projector size
    cv::Rect2d targetRect;                           // viewer camera px
    cv::Size content;
    double rmsCameraPx = 0, rmsProjectorPx = 0;      // the fit's error at the corners
    std::string path;                                // where it is stored
    uint64_t version = 0;                            // ProjectorFrame::mapVersion
};

// The daemon's surface state (loop side).
struct SurfaceState {
    bool mode = false;  // surface mode (else planar)
    std::optional<SurfaceMap> map;
    std::string problem;  // why the stored map is not in use, for status
    // While a calibration runs: the pattern on the display.
    std::shared_ptr<const vision::surface::CheckerboardPattern> pattern;
    uint64_t nextVersion = 1;
};

// Parses a stored map's text (CONVENTIONS.md MAP.yml plus the fit's
// figures). Throws std::runtime_error naming `origin` and the key.
SurfaceMap parseSurfaceMap(const std::string& yaml, const std::string& origin);

// status's "surface" object.
nlohmann::json surfaceMapJson(const SurfaceMap& m);

// A surface calibration's inputs, by value for the worker.
struct SurfaceCalibration {
    std::shared_ptr<const vision::surface::CheckerboardPattern> pattern;
    cv::Size content;
    double maxRmsPx = 1.0;
    // The photograph: a passed descriptor, else a path, else (neither)
    // rendered by the simulated viewer camera.
    std::shared_ptr<drivers::UniqueFd> fd;
    std::string path;
    std::string label;  // the photograph's name, for messages
    uint64_t seed = 1;
    std::string mapPath;  // where the map is stored
};

// Stage one: the photograph, read or rendered, and the board found in it.
struct SurfaceDetected {
    std::string error;  // empty: found
    cv::Size camera;
    std::vector<cv::Point2d> corners;
    double ms = 0;
};
SurfaceDetected captureAndDetect(const SurfaceCalibration& c);

// Stage two: the fit, refused when too poor, and the map stored atomically.
struct SurfaceStored {
    std::string error;  // empty: stored
    std::optional<SurfaceMap> map;
    nlohmann::json figures;  // for the reply
    double ms = 0;
};
SurfaceStored fitAndStore(const SurfaceCalibration& c, const SurfaceDetected& d);

// The simulated viewer camera's 640x480 photograph of `projectorImage`
// thrown onto a concave cylinder (r = 1.2 m) 2 m away.
cv::Mat renderSimulatedViewerCapture(const cv::Mat& projectorImage, uint64_t seed);

}  // namespace keystone::daemon
