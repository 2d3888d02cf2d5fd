// The live calibrations run through the socket (`calibrate projector`,
// `calibrate camera` and `calibrate abort`; `--record DIR` keeps the
// session for keystone-tool calibrate-procam or calibrate-camera): the
// daemon projects what the calibration asks for, feeds it the camera's
// frames, tells subscribers how far it got and what is missing, and on
// success solves on the worker, writes calibration.yml atomically and
// tracks with the new calibration. An abort or a failure leaves the file
// and the calibration in use as they were. A calibration whose client
// went away goes on to the end (or to an abort from another client).
//
// This header holds the loop-side state and the pure helpers;
// daemon/live_calibration.cpp ties them to the daemon.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>

#include "drivers/unique_fd.hpp"
#include "vision/camera_session.hpp"
#include "vision/procam_session.hpp"

namespace keystone::daemon {

struct LiveCalibration {
    std::string what;     // "projector" or "camera"
    uint64_t client = 0;  // the connection waiting for the result (it may have gone; the calibration goes on)
    std::unique_ptr<vision::ProCamSession> procam;
    std::unique_ptr<vision::CameraSession> camera;
    cv::Mat dark;  // what the projector shows while the camera is calibrated
    bool solving = false;  // the poses are in; the worker solves
    // Where the session is recorded (vision/procam_captures.hpp), when asked.
    std::shared_ptr<drivers::UniqueFd> recordDir;
    std::string recordLabel;
    uint64_t frames = 0;   // camera frames fed so far
};

// The crosses for a projector of `width` x `height`: the 854x480 grid's
// sizes scaled with the width, so that a cross covers as many camera pixels
// on any projector.
vision::CrossGrid crossGridFor(int width, int height);

// What `calibrate projector` replies and reports when stored.
nlohmann::json procamSolutionJson(const vision::ProCamSolution& s);

}  // namespace keystone::daemon
