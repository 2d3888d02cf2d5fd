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
#include "vision/graycode_session.hpp"
#include "vision/procam_session.hpp"

namespace keystone::daemon {

struct LiveCalibration {
    std::string what;     // "projector" or "camera"
    uint64_t client = 0;  // the connection waiting for the result (it may have gone; the calibration goes on)
    // The projector's, by its method: the crosses on a card, or the Gray
    // code over a printed board.
    std::unique_ptr<vision::ProCamSession> procam;
    std::unique_ptr<vision::GrayCodeSession> graycode;
    std::unique_ptr<vision::CameraSession> camera;
    cv::Mat dark;  // what the projector shows while the camera is calibrated
    bool solving = false;  // the poses are in; the worker solves
    // Where the session is recorded (vision/procam_captures.hpp), when asked.
    std::shared_ptr<drivers::UniqueFd> recordDir;
    std::string recordLabel;
    uint64_t frames = 0;   // camera frames fed so far
    // The Gray code: this session's number (a decode that comes back after
    // an abort is not for the next one), the poses' frames kept to record.
    uint64_t id = 0;
    std::vector<std::vector<cv::Mat>> keptFrames;

    // The projector session running, whichever the method; null for the
    // camera's.
    vision::ProjectorSession* projector() const {
        if (procam) return procam.get();
        return graycode.get();
    }
    std::string method() const { return graycode ? "graycode" : "crosses"; }
};

// The crosses for a projector of `width` x `height`: the 854x480 grid's
// sizes scaled with the width, so that a cross covers as many camera pixels
// on any projector.
vision::CrossGrid crossGridFor(int width, int height);

// What `calibrate projector` replies and reports when stored.
nlohmann::json procamSolutionJson(const vision::ProCamSolution& s);
nlohmann::json grayCodeSolutionJson(const vision::GrayCodeSolution& s);

// A projector session recorded (vision/procam_captures.hpp,
// vision/graycode_captures.hpp): every pose's frames as pose_PP_FF.png,
// then procam.yml, atomically, then the directory synced. Throws on
// failure, naming `label`.
void writeProjectorRecording(int dirFd, const std::string& label, const std::vector<std::vector<cv::Mat>>& frames,
                             const std::string& procamYml);

// Why a solve whose held-out points back-project `meanPx` off is refused
// (above calibration.max_error_px), empty when it is not.
std::string heldOutRefusal(const char* points, double meanPx, double maxError);

// The event broadcast for a step of a live session.
nlohmann::json projectorStepEvent(const vision::ProCamStep& step, const vision::ProjectorSession& session);

}  // namespace keystone::daemon
