// keystoned's manager: owns the frame source, the pipeline, the display, the
// control server and every loop source, and ties them together on one
// sd-event loop. Frames are processed as they come (a timer paces the
// simulated rig and replays, a V4L2 device wakes the loop itself); a frame
// that is late is dropped, never queued.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <fstream>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "daemon/config.hpp"
#include "daemon/content.hpp"
#include "daemon/control_server.hpp"
#include "daemon/display.hpp"
#include "daemon/event_loop.hpp"
#include "daemon/live_calibration.hpp"
#include "daemon/recorder.hpp"
#include "daemon/surface_mode.hpp"
#include "daemon/worker.hpp"
#include "drivers/frame_source.hpp"
#include "drivers/sim_source.hpp"
#include "vision/planar/tracker.hpp"

namespace keystone::daemon {

// What the daemon is doing, as in the trace's "state".
// Surface: the stored surface map drives the output (or a surface
// calibration projects its board); the tracker does not run.
// NoCamera: the camera is not there (unplugged, or not yet plugged in); the
// socket keeps serving and the camera is opened again when it appears, the
// state then going back to what the frames say.
enum class State { Searching, Tracking, Paused, Surface, NoCamera };
const char* toString(State s);

struct DaemonOptions {
    std::string configPath;  // re-read on SIGHUP
    std::string socketPath;  // overrides the configuration's when not empty
    std::string tracePath;   // one trace line per frame when not empty ("-": stdout)
    // Instead of the configured camera and display when set (tests: a
    // source or display that fails on cue).
    std::function<std::unique_ptr<drivers::FrameSource>()> sourceFactory;
    std::function<std::unique_ptr<Display>()> displayFactory;
};

class Daemon {
public:
    // Starts everything: throws std::runtime_error (naming what and why) on
    // a failure that keeps the daemon from running at all (socket, config,
    // simulated rig). A camera that is missing is not one: it is retried.
    Daemon(EventLoop& loop, Config config, DaemonOptions options);
    ~Daemon();
    Daemon(const Daemon&) = delete;
    Daemon& operator=(const Daemon&) = delete;

    // SIGHUP: re-reads the configuration file and applies what can change
    // while running (content, control group, client limit, frame rate);
    // a bad file is reported and the running configuration kept.
    void reload();

private:
    // Start-up.
    void openSource();
    // A camera that cannot be opened yet is not fatal: the problem is kept
    // for status, logged once, and the open retried with back-off while the
    // socket keeps answering.
    void openCamera(const std::function<std::unique_ptr<drivers::FrameSource>()>& open);
    void setupCalibration();
    void loadState();
    void saveState();
    // The calibration file's pair; none when it is absent, corrupt (set
    // aside) or unreadable (kept, calibrationUnreadable_, tried again).
    std::optional<vision::ProCamPair> readCalibration(const std::string& path);
    void startTracker();
    // Tries the state files that could not be read again, with back-off.
    void retryFiles();
    void scheduleFilesRetry();
    void startPacing();

    // Frames.
    void onTick();
    void onReadable(uint32_t revents);
    void sourceLost(const std::string& why);
    void onReopen();
    void processFrame(const drivers::Frame& frame);
    // processFrame(), an exception out of it counted as a frame error.
    void handleFrame(const drivers::Frame& frame);
    void frameError(const std::string& what);
    // Arms the tick for the next deadline after a frame (or a failed one).
    void scheduleTick();
    void onSecond();
    // Sets the state, except while the camera is away: then NoCamera stays.
    void setState(State s);
    bool cameraAway() const { return !source_ || cameraLost_; }
    void publishStatus();

    // Commands. A reply now, or nullopt: the work went to the worker and
    // its completion replies (ControlServer::reply).
    std::optional<nlohmann::json> handle(const Request& request, RequestContext& context);
    nlohmann::json status() const;
    std::optional<nlohmann::json> setContent(const Request& request, RequestContext& context);
    std::optional<nlohmann::json> snapshot(const Request& request, RequestContext& context);
    std::optional<nlohmann::json> record(const Request& request, RequestContext& context);
    std::optional<nlohmann::json> startRecording(const Request& request, RequestContext& context);
    void stopRecording(const std::string& why);
    std::string clientPath(const std::string& path) const;
    // Live content from a capture device (daemon/capture_commands.cpp).
    std::optional<nlohmann::json> setCapture(const ContentSpec& spec, std::shared_ptr<drivers::UniqueFd> fd,
                                             const std::string& name, uint64_t client);
    // Watches the capture device of content_, if it has one; called
    // whenever content_ changes (the old content's watch goes with it).
    void watchContent();
    // Surface mode (daemon/surface_commands.cpp).
    bool surfaceActive() const { return surface_.mode || surface_.pattern != nullptr; }
    void loadSurfaceMap();
    // Sets what surface mode shows on `out`; false when it shows nothing.
    bool surfaceFrame(ProjectorFrame& out);
    // Fills `out` to show `image` as it is (a calibration pattern: no
    // pre-warp, no green frame), counting a new image as new content.
    void showUnwarped(const cv::Mat& image, ProjectorFrame& out);
    void showSurfacePattern();
    void surfaceStatus(nlohmann::json& j) const;
    std::optional<nlohmann::json> surfaceCommand(const Request& request, RequestContext& context);
    std::optional<nlohmann::json> calibrateSurface(const Request& request, RequestContext& context);
    void surfaceCalibrationFailed(uint64_t client, const std::string& why);
    // `calibrate abort` while a surface calibration runs.
    nlohmann::json abortSurfaceCalibration();
    std::optional<SurfaceMap> loadOneSurfaceMap(const std::string& path);
    void openSecondOutput(cv::Size projector);
    void showSecondOutput(const cv::Mat& content, uint64_t contentVersion,
                          const std::shared_ptr<const drivers::CapturedBuffer>& buffer = nullptr);
    // Captures and detects the board on projector `lit`, then the next
    // projector's, then fits them all (SurfaceCalibration::projectors).
    void surfaceCapture(SurfaceCalibration c, std::vector<SurfaceDetected> done, uint64_t client);
    // A projector's board found (or not): the next projector's capture, or the fit and store.
    void surfaceDetected(SurfaceCalibration c, std::vector<SurfaceDetected> done, SurfaceDetected d, uint64_t client);
    // Triangulated (daemon/surface_triangulate.cpp): the board shown, the
    // board camera's frames fed until one shows it.
    void surfaceBoardCapture(SurfaceCalibration c, uint64_t client);
    void surfaceBoardFrame(const drivers::Frame& frame);
    // Live calibrations (daemon/live_calibration.cpp): started by a
    // calibrate request, fed every camera frame, drawn on the output.
    std::optional<nlohmann::json> calibrateLive(const Request& request, RequestContext& context);
    void liveFrame(const drivers::Frame& frame);
    bool liveOutput(ProjectorFrame& out);
    void liveStatus(nlohmann::json& j) const;
    void solveLive();
    // How a live calibration's solve ends (daemon/live_calibration.cpp):
    // failed (the `failed` event, the log line and the error reply, the
    // calibration in use kept), stored (the log line, the `stored` event
    // with the figures, the state and the reply), or not started because
    // the worker is full.
    void liveFailed(uint64_t client, const std::string& what, nlohmann::json failedEvent, const std::string& error);
    void liveStored(uint64_t client, nlohmann::json storedEvent, nlohmann::json figures, const std::string& logText);
    void liveWorkerFull(uint64_t client, const std::string& what);
    // A projector calibration stored: the daemon tracks with the new pair.
    void liveAdopt(const vision::ProCamPair& pair);
    // `calibrate projector` with the Gray code
    // (daemon/live_graycode_calibration.cpp): each pose captured is decoded
    // on the worker and handed back to the session.
    std::optional<nlohmann::json> startLiveGrayCode(const Request& request, std::unique_ptr<LiveCalibration> live,
                                                    cv::Size projector);
    void liveGrayCodeCaptured();
    void liveGrayCodeDecoded(uint64_t session, const std::optional<vision::GrayCodeView>& view,
                             std::shared_ptr<std::vector<cv::Mat>> frames);
    void solveLiveGrayCode();
    // The calibration check and `calibrate refine`
    // (daemon/calibration_refine.cpp).
    void driftStatus(nlohmann::json& j) const;
    void checkDrift();  // once a second: logs and reports a change of verdict
    std::optional<nlohmann::json> calibrateRefine(const Request& request, RequestContext& context);
    // Solves and stores on the worker; the completion replies to `client`
    // (none: the automatic second round). False when the worker is full.
    bool startRefine(std::optional<uint64_t> client);
    void followUpRefine();
    // `calibrate camera` (daemon/live_camera_calibration.cpp).
    std::optional<nlohmann::json> startLiveCamera(const Request& request, RequestContext& context,
                                                  std::unique_ptr<LiveCalibration> live);
    void liveCameraFrame(const drivers::Frame& frame);
    void solveLiveCamera();
    // The file or directory a request names: the descriptor it passed, or
    // (root and the daemon's user only) nullptr and the path in `*path`. An
    // error reply when neither may be used.
    std::optional<nlohmann::json> clientTarget(const Request& request, RequestContext& context, bool directory,
                                               std::shared_ptr<drivers::UniqueFd>* fd, std::string* path) const;

    EventLoop& loop_;
    Config config_;
    DaemonOptions options_;

    std::unique_ptr<drivers::FrameSource> source_;
    drivers::SimSource* sim_ = nullptr;  // source_, when it is the simulated rig
    std::unique_ptr<Display> display_;
    std::optional<vision::ProCamPair> pair_;
    // The calibration file's camera, when it has no projector keys yet (a
    // new board: calibrate-camera done, calibrate projector not).
    std::optional<vision::CameraModel> cameraOnly_;
    std::unique_ptr<vision::PlanarTracker> tracker_;
    std::shared_ptr<Content> content_;
    std::string contentName_;  // the client's name for passed content
    std::unique_ptr<Recorder> recorder_;
    std::unique_ptr<ControlServer> server_;
    std::ofstream traceFile_;
    std::ostream* trace_ = nullptr;

    Source tick_;     // paces timer-driven sources
    Source io_;       // a pollable source's fd
    Source reopen_;   // retries a lost camera
    Source second_;   // per-second figures
    Source contentIo_;  // the capture device of live content
    uint64_t periodUsec_ = 33333;
    uint64_t deadlineUsec_ = 0;
    uint64_t reopenDelayMs_ = 250;
    bool sourceEnded_ = false;
    bool cameraLost_ = false;  // source_ hung up; dropped at the next reopen
    std::string sourceProblem_;
    std::string calibrationProblem_;
    std::string frameSizeProblem_;
    std::string stateProblem_;
    bool calibrationUnreadable_ = false;
    bool stateUnreadable_ = false;
    Source filesRetry_;
    uint64_t filesRetryMs_ = 1000;
    uint64_t frameErrors_ = 0;  // frames lost to an exception (source or processing)
    std::string frameErrorText_;

    State state_ = State::Searching;
    bool paused_ = false;
    bool ready_ = false;
    // The last good correction: projected while searching again or paused.
    std::optional<Eigen::Matrix3d> prewarp_;
    SurfaceState surface_;
    std::unique_ptr<LiveCalibration> live_;  // a live calibration, while one runs
    std::optional<vision::Plane> plane_;
    Eigen::Matrix3d H_cam_proj_ = Eigen::Matrix3d::Identity();
    cv::Mat lastCamera_;
    cv::Mat shownContent_;         // the content frame last handed to the display
    std::shared_ptr<const drivers::CapturedBuffer> shownBuffer_;  // or the captured buffer
    uint64_t contentVersion_ = 0;  // bumped whenever that frame changes

    uint64_t framesProcessed_ = 0;
    uint64_t framesDropped_ = 0;
    uint64_t framesThisSecond_ = 0;
    uint64_t secondStartUsec_ = 0;
    double frameRate_ = 0;
    double lastMs_ = 0;
    bool exposureInterference_ = false;  // the tracker sees the projector's colour fields in bands
    unsigned brokenHistory_ = 0;  // one bit a frame, newest lowest: the frame seen on two surfaces

    // state.json writes, coalesced: one on the worker at a time, and one
    // more after it when the state changed meanwhile.
    bool stateWriting_ = false;
    bool stateDirty_ = false;
    uint64_t recordDropped_ = 0;  // frames the recordings so far could not keep
    bool driftSuspect_ = false;   // the calibration check's last verdict
    bool refining_ = false;       // a refined calibration is being written
    bool refineFollowUp_ = false;  // a second round is due once new poses are kept

    // Last, so it goes first: queued writes finish and completions (which
    // use the members above) are discarded before anything else is torn
    // down.
    std::unique_ptr<Worker> worker_;
};

}  // namespace keystone::daemon
