// keystoned's manager: owns the frame source, the pipeline, the display, the
// control server and every loop source, and ties them together on one
// sd-event loop. Frames are processed as they come (a timer paces the
// simulated rig and replays, a V4L2 device wakes the loop itself); a frame
// that is late is dropped, never queued.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "daemon/config.hpp"
#include "daemon/content.hpp"
#include "daemon/control_server.hpp"
#include "daemon/display.hpp"
#include "daemon/event_loop.hpp"
#include "daemon/recorder.hpp"
#include "drivers/frame_source.hpp"
#include "drivers/sim_source.hpp"
#include "vision/planar/tracker.hpp"

namespace keystone::daemon {

// What the daemon is doing, as in the trace's "state".
enum class State { Searching, Tracking, Paused };
const char* toString(State s);

struct DaemonOptions {
    std::string configPath;  // re-read on SIGHUP
    std::string socketPath;  // overrides the configuration's when not empty
    std::string tracePath;   // one trace line per frame when not empty ("-": stdout)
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
    void setupCalibration();
    void loadState();
    void saveState();
    void startPacing();

    // Frames.
    void onTick();
    void onReadable(uint32_t revents);
    void sourceLost(const std::string& why);
    void onReopen();
    void processFrame(const drivers::Frame& frame);
    void onSecond();
    void setState(State s);
    void publishStatus();

    // Commands.
    nlohmann::json handle(const Request& request);
    nlohmann::json status() const;
    nlohmann::json setContent(const ContentSpec& spec);
    nlohmann::json snapshot(const std::string& dir);
    nlohmann::json record(const Request& request);
    void stopRecording(const std::string& why);
    std::string clientPath(const std::string& path) const;

    EventLoop& loop_;
    Config config_;
    DaemonOptions options_;

    std::unique_ptr<drivers::FrameSource> source_;
    drivers::SimSource* sim_ = nullptr;  // source_, when it is the simulated rig
    std::unique_ptr<Display> display_;
    std::optional<vision::ProCamPair> pair_;
    std::unique_ptr<vision::PlanarTracker> tracker_;
    std::unique_ptr<Content> content_;
    std::unique_ptr<Recorder> recorder_;
    std::unique_ptr<ControlServer> server_;
    std::ofstream traceFile_;
    std::ostream* trace_ = nullptr;

    Source tick_;     // paces timer-driven sources
    Source io_;       // a pollable source's fd
    Source reopen_;   // retries a lost camera
    Source second_;   // per-second figures
    uint64_t periodUsec_ = 33333;
    uint64_t deadlineUsec_ = 0;
    uint64_t reopenDelayMs_ = 250;
    bool sourceEnded_ = false;
    std::string sourceProblem_;
    std::string calibrationProblem_;
    std::string frameSizeProblem_;

    State state_ = State::Searching;
    bool paused_ = false;
    bool ready_ = false;
    // The last good correction: projected while searching again or paused.
    std::optional<Eigen::Matrix3d> prewarp_;
    std::optional<vision::Plane> plane_;
    Eigen::Matrix3d H_cam_proj_ = Eigen::Matrix3d::Identity();
    cv::Mat lastCamera_;
    cv::Mat shownContent_;         // the content frame last handed to the display
    uint64_t contentVersion_ = 0;  // bumped whenever that frame changes

    uint64_t framesProcessed_ = 0;
    uint64_t framesDropped_ = 0;
    uint64_t framesThisSecond_ = 0;
    uint64_t secondStartUsec_ = 0;
    double frameRate_ = 0;
    double lastMs_ = 0;
    bool exposureInterference_ = false;  // the tracker sees the projector's colour fields in bands
};

}  // namespace keystone::daemon
