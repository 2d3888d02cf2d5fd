#include "daemon/daemon.hpp"

#include <grp.h>
#include <sys/epoll.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <stdexcept>

#include "daemon/trace.hpp"
#include "drivers/calibration_store.hpp"
#include "drivers/files.hpp"
#include "drivers/replay_source.hpp"
#include "sim/rig.hpp"
#ifdef KEYSTONE_HAVE_LIBCAMERA
#include "drivers/libcamera_source.hpp"
#endif
#ifdef KEYSTONE_HAVE_V4L2
#include "drivers/v4l2_source.hpp"
#endif

namespace keystone::daemon {

namespace fs = std::filesystem;

namespace {

constexpr uint64_t kMaxReopenDelayMs = 8000;

void logLine(const std::string& line) { std::fprintf(stderr, "keystoned: %s\n", line.c_str()); }

std::optional<gid_t> resolveGroup(const std::string& name) {
    if (name.empty()) return std::nullopt;
    const group* g = ::getgrnam(name.c_str());
    if (!g) {
        logLine("control group '" + name + "' does not exist; only root and our own user may change settings");
        return std::nullopt;
    }
    return g->gr_gid;
}

constexpr uint64_t kMaxFilesRetryMs = 60000;

// A file the daemon cannot use is moved out of the way, not deleted (it
// may be worth a look) and not left to fail again on every start; each
// one kept (PATH.corrupt.N), none overwritten.
void setAside(const std::string& path, const std::string& why) {
    try {
        logLine(why + "; set aside as " + drivers::setAsideCorrupt(path));
    } catch (const std::exception& e) {
        logLine(why + "; " + e.what());
    }
}

// Whether there is a file to read at `path`: true also when looking fails
// for another reason than its absence (the read then says why).
bool present(const std::string& path) {
    std::error_code ec;
    return fs::exists(path, ec) || ec;
}

nlohmann::json planeJson(const vision::Plane& p) {
    return {{"n", {p.n.x(), p.n.y(), p.n.z()}}, {"d", p.d}};
}

}  // namespace

const char* toString(State s) {
    switch (s) {
        case State::Searching: return "searching";
        case State::Tracking: return "tracking";
        case State::Paused: return "paused";
        case State::Surface: return "surface";
        case State::NoCamera: return "no_camera";
    }
    return "?";
}

Daemon::Daemon(EventLoop& loop, Config config, DaemonOptions options)
    : loop_(loop), config_(std::move(config)), options_(std::move(options)) {
    worker_ = std::make_unique<Worker>(loop_, static_cast<size_t>(config_.workerQueue));
    {
        std::error_code ec;
        fs::create_directories(stateDirectory(config_), ec);
        if (ec) logLine("Failed to create state directory " + stateDirectory(config_) + ": " + ec.message());
    }
    if (!options_.tracePath.empty()) {
        if (options_.tracePath == "-") {
            trace_ = &std::cout;
        } else {
            traceFile_.open(options_.tracePath, std::ios::out | std::ios::trunc);
            if (!traceFile_) throw std::runtime_error("Failed to open " + options_.tracePath + " for writing");
            trace_ = &traceFile_;
        }
    }
    openSource();
    setupCalibration();
    display_ = options_.displayFactory
                   ? options_.displayFactory()
                   : makeDisplay(config_, loop_, sim_,
                                 pair_ ? cv::Size(pair_->projector.width, pair_->projector.height) : cv::Size());
    content_ = std::make_unique<Content>(config_.content, config_.contentWidth, config_.contentHeight);
    surface_.mode = config_.surfaceMode;
    loadState();
    loadSurfaceMap();
    if (calibrationUnreadable_ || stateUnreadable_) scheduleFilesRetry();

    ControlServerOptions so;
    so.path = options_.socketPath.empty() ? socketPath(config_) : options_.socketPath;
    so.maxClients = config_.maxClients;
    so.maxClientsPerUid = config_.maxClientsPerUid;
    so.idleTimeoutSec = config_.idleTimeoutSec;
    so.controlGroup = resolveGroup(config_.controlGroup);
    server_ = std::make_unique<ControlServer>(loop_, so,
                                              [this](const Request& r, RequestContext& c) { return handle(r, c); });

    second_ = loop_.addTimer(loop_.now() + 1000000, [this](uint64_t) { onSecond(); });
    secondStartUsec_ = loop_.now();
    startPacing();
    logLine("serving " + server_->path() + "; camera: " + (source_ ? source_->describe() : sourceProblem_) +
            "; display: " + display_->describe());
    publishStatus();
}

Daemon::~Daemon() {
    // The recording's frames and its sync are queued; the worker finishes
    // them as it goes.
    if (recorder_) stopRecording("shutting down");
}

void Daemon::openCamera(const std::function<std::unique_ptr<drivers::FrameSource>()>& open) {
    try {
        source_ = open();
        sourceProblem_.clear();
        reopenDelayMs_ = 250;
    } catch (const std::exception& e) {
        if (sourceProblem_ != e.what()) logLine(std::string(e.what()) + "; retrying");
        sourceProblem_ = e.what();
        source_.reset();
    }
}

void Daemon::openSource() {
    sim_ = nullptr;
    if (options_.sourceFactory) {
        openCamera(options_.sourceFactory);
        return;
    }
    switch (config_.camera) {
        case CameraKind::Sim: {
            const drivers::SimSourceOptions o = simSourceOptions(config_);
            try {
                auto s = std::make_unique<drivers::SimSource>(o);
                sim_ = s.get();
                source_ = std::move(s);
            } catch (const std::invalid_argument& e) {
                throw std::runtime_error(config_.path + ": sim.scenario: " + e.what());
            }
            break;
        }
        case CameraKind::Replay:
            source_ = std::make_unique<drivers::ReplaySource>(config_.replayDir);
            break;
        case CameraKind::V4L2:
#ifdef KEYSTONE_HAVE_V4L2
            openCamera([this] {
                drivers::V4l2Options o;
                o.device = config_.device;
                o.width = config_.cameraWidth;
                o.height = config_.cameraHeight;
                o.frameRate = config_.frameRate;
                o.pixelFormat = config_.pixelFormat;
                o.controls = config_.controls;
                return std::make_unique<drivers::V4l2Source>(o);
            });
#else
            throw std::runtime_error(config_.path + ": camera.source: \"v4l2\" is not built in (KEYSTONE_V4L2=OFF)");
#endif
            break;
        case CameraKind::Libcamera:
#ifdef KEYSTONE_HAVE_LIBCAMERA
            openCamera([this] {
                drivers::LibcameraOptions o;
                o.id = config_.cameraId;
                o.width = config_.cameraWidth;
                o.height = config_.cameraHeight;
                o.frameRate = config_.frameRate;
                o.pixelFormat = config_.pixelFormat;
                o.controls = config_.controls;
                return std::make_unique<drivers::LibcameraSource>(o);
            });
#else
            throw std::runtime_error(config_.path +
                                     ": camera.source: \"libcamera\" is not built in (KEYSTONE_LIBCAMERA=OFF)");
#endif
            break;
    }
}

std::optional<vision::ProCamPair> Daemon::readCalibration(const std::string& path) {
    calibrationUnreadable_ = false;
    cameraOnly_.reset();
    if (!present(path)) return std::nullopt;
    try {
        return drivers::loadCalibrationFile(path);
    } catch (const vision::CalibrationError& e) {
        // The camera's keys and none of the projector's: a board half-way
        // through calibrating, not a corrupt file.
        try {
            bool projectorKeys = true;
            const vision::CameraModel camera =
                vision::parseCameraCalibration(drivers::readStateFile(path), path, &projectorKeys);
            if (!projectorKeys) {
                cameraOnly_ = camera;
                calibrationProblem_ =
                    path + ": the camera's keys only; run keystonectl calibrate projector --card WxH";
                return std::nullopt;
            }
        } catch (const std::exception&) {
        }
        calibrationProblem_ = e.what();
        setAside(path, std::string("bad calibration: ") + e.what());
    } catch (const drivers::UnreadableFile& e) {
        // Kept where it is: an SD card that fails a read today may read
        // tomorrow, and a calibration is hours of work.
        calibrationUnreadable_ = true;
        const std::string problem = std::string(e.what()) + "; kept, reading it again later";
        if (problem != calibrationProblem_) logLine(problem);
        calibrationProblem_ = problem;
    } catch (const std::exception& e) {
        calibrationProblem_ = e.what();
        setAside(path, std::string("bad calibration: ") + e.what());
    }
    return std::nullopt;
}

void Daemon::setupCalibration() {
    const std::string path = statePath(config_, config_.calibration);
    const std::optional<vision::ProCamPair> fromFile = readCalibration(path);
    if (sim_ && cameraOnly_ && cameraOnly_->width == sim_->calibration().camera.width &&
        cameraOnly_->height == sim_->calibration().camera.height) {
        // As on a new board: the camera known, the projector not yet.
        logLine(calibrationProblem_);
    } else if (sim_) {
        const vision::ProCamPair& rig = sim_->calibration();
        if (fromFile && fromFile->camera.width == rig.camera.width && fromFile->camera.height == rig.camera.height &&
            fromFile->projector.width == rig.projector.width && fromFile->projector.height == rig.projector.height) {
            pair_ = fromFile;
        } else {
            // The simulated rig knows its own calibration: store it so the
            // state directory looks as it does on a calibrated board (not
            // over a file that could not be read).
            pair_ = rig;
            try {
                if (!calibrationUnreadable_) drivers::saveCalibrationFile(path, rig);
            } catch (const std::exception& e) {
                logLine(e.what());
            }
        }
    } else if (auto* replay = dynamic_cast<drivers::ReplaySource*>(source_.get())) {
        pair_ = replay->calibration();
        config_.greenFramePx = replay->scene().greenFramePx;
    } else {
        pair_ = fromFile;
        if (!pair_ && calibrationProblem_.empty())
            calibrationProblem_ = "no calibration file " + path + "; projecting without correction";
    }
    if (pair_) startTracker();
    else logLine(calibrationProblem_);
}

void Daemon::startTracker() {
    vision::TrackerConfig tc;
    tc.greenFramePx = config_.greenFramePx;
    tc.contentWidth = config_.contentWidth;
    tc.contentHeight = config_.contentHeight;
    tc.scalar = config_.filter;
    // What is projected now is seen with the next camera frame.
    tc.smoothing.leadFrames = 1.0;
    tracker_ = std::make_unique<vision::PlanarTracker>(*pair_, tc);
}

void Daemon::loadState() {
    const std::string path = statePath(config_, "state.json");
    stateUnreadable_ = false;
    if (!present(path)) {
        stateProblem_.clear();
        return;
    }
    std::string text;
    try {
        text = drivers::readStateFile(path);
    } catch (const drivers::UnreadableFile& e) {
        // Kept, and read again later until a command saves a new state.
        const std::string problem = std::string(e.what()) + "; kept, reading it again later";
        if (problem != stateProblem_) logLine(problem);
        stateProblem_ = problem;
        stateUnreadable_ = true;
        return;
    }
    stateProblem_.clear();
    try {
        const auto j = nlohmann::json::parse(text);
        paused_ = j.value("paused", false);
        if (j.contains("mode")) surface_.mode = j.at("mode").get<std::string>() == "surface";
        if (const auto it = j.find("content"); it != j.end()) {
            const std::string kind = it->at("kind").get<std::string>();
            ContentSpec spec;
            spec.value = it->at("value").get<std::string>();
            if (kind == "pattern") spec.kind = ContentKind::Pattern;
            else if (kind == "image") spec.kind = ContentKind::Image;
            else if (kind == "video") spec.kind = ContentKind::Video;
            else if (kind == "capture") spec.kind = ContentKind::Capture;
            else throw std::runtime_error("content.kind: unknown '" + kind + "'");
            if (it->contains("name")) contentName_ = it->at("name").get<std::string>();
            try {
                if (spec.kind == ContentKind::Capture)
                    throw std::runtime_error("the capture device " + spec.value +
                                             " is not opened again (its descriptor was a client's)");
                content_ = std::make_unique<Content>(spec, config_.contentWidth, config_.contentHeight);
            } catch (const std::exception& e) {
                logLine(std::string("saved content unusable, keeping the configured one: ") + e.what());
            }
        }
        if (paused_) state_ = State::Paused;
    } catch (const std::exception& e) {
        setAside(path, "bad state file " + path + ": " + e.what());
    }
}

void Daemon::scheduleFilesRetry() {
    if (filesRetry_) {
        filesRetry_.setTime(loop_.now() + filesRetryMs_ * 1000);
        filesRetry_.oneshot();
    } else {
        filesRetry_ = loop_.addTimer(loop_.now() + filesRetryMs_ * 1000, [this](uint64_t) { retryFiles(); });
    }
    filesRetryMs_ = std::min(kMaxFilesRetryMs, filesRetryMs_ * 2);
}

void Daemon::retryFiles() {
    if (calibrationUnreadable_) {
        const std::string path = statePath(config_, config_.calibration);
        const std::optional<vision::ProCamPair> fromFile = readCalibration(path);
        if (!calibrationUnreadable_) {
            calibrationProblem_.clear();
            const bool own = !sim_ && !dynamic_cast<drivers::ReplaySource*>(source_.get());
            if (fromFile && own) {
                pair_ = fromFile;
                startTracker();
                logLine("calibration " + path + " read");
            } else if (own && !pair_) {
                calibrationProblem_ = "no calibration file " + path + "; projecting without correction";
            }
        }
    }
    if (stateUnreadable_) loadState();
    if (calibrationUnreadable_ || stateUnreadable_) scheduleFilesRetry();
    else filesRetryMs_ = 1000;
    publishStatus();
}

void Daemon::saveState() {
    // Written on the worker (two fsyncs), coalesced: while one write is on
    // its way, changes only mark the state dirty, and one more write after
    // it takes the state as it is then. A storm of pause/resume costs two
    // writes, not two per command.
    if (stateWriting_) {
        stateDirty_ = true;
        return;
    }
    nlohmann::json j = {
        {"paused", paused_},
        {"mode", surface_.mode ? "surface" : "planar"},
        {"content", {{"kind", toString(content_->spec().kind)}, {"value", content_->spec().value}}},
    };
    if (!contentName_.empty()) j["content"]["name"] = contentName_;
    stateWriting_ = true;
    stateDirty_ = false;
    worker_->post(
        [this, path = statePath(config_, "state.json"), text = j.dump(2) + "\n"]() -> Worker::Completion {
            std::string error;
            try {
                drivers::writeFileAtomic(path, text);
            } catch (const std::exception& e) {
                error = e.what();
            }
            return [this, error] {
                if (!error.empty()) {
                    logLine(error);
                } else {
                    // What could not be read is superseded by what was just saved.
                    stateUnreadable_ = false;
                    stateProblem_.clear();
                }
                stateWriting_ = false;
                if (stateDirty_) saveState();
            };
        },
        /*reserved=*/true);
}

void Daemon::startPacing() {
    const double rate = config_.camera == CameraKind::Replay
                            ? dynamic_cast<drivers::ReplaySource&>(*source_).scene().frameRate
                            : config_.frameRate;
    // At least a microsecond whatever the rate (the drop count divides by it).
    periodUsec_ = std::max<uint64_t>(1, static_cast<uint64_t>(1e6 / rate));
    if (!source_) {
        // Camera absent: READY now so systemd does not time the start out;
        // STATUS= says what is missing.
        if (!ready_) {
            ready_ = true;
            notify("READY=1");
        }
        setState(State::NoCamera);
        reopen_ = loop_.addTimer(loop_.now() + reopenDelayMs_ * 1000, [this](uint64_t) { onReopen(); });
        return;
    }
    if (source_->pollFd() >= 0) {
        io_ = loop_.addIo(source_->pollFd(), EPOLLIN, [this](uint32_t revents) { onReadable(revents); });
    } else {
        deadlineUsec_ = loop_.now();
        tick_ = loop_.addTimer(deadlineUsec_, [this](uint64_t) { onTick(); });
    }
}

void Daemon::onTick() {
    drivers::Frame frame;
    bool have = false;
    try {
        have = source_->next(&frame);
    } catch (const std::exception& e) {
        // One frame lost, not the source: tried again at the next tick. Only
        // the source saying it has no more frames ends it.
        frameError(source_->describe() + ": " + e.what());
        scheduleTick();
        return;
    }
    if (!have) {
        if (!sourceEnded_) logLine(source_->describe() + ": no more frames");
        sourceEnded_ = true;
        publishStatus();
        return;
    }
    handleFrame(frame);
    scheduleTick();
}

void Daemon::handleFrame(const drivers::Frame& frame) {
    try {
        processFrame(frame);
    } catch (const std::exception& e) {
        frameError("Failed to process frame " + std::to_string(frame.sequence) + ": " + e.what());
    }
}

void Daemon::frameError(const std::string& what) {
    ++frameErrors_;
    // Once per distinct problem: a source that fails every frame the same
    // way is one line, counted in status.
    if (what != frameErrorText_) logLine(what + "; frame dropped");
    frameErrorText_ = what;
}

void Daemon::scheduleTick() {
    // Next deadline one period on; ticks that passed while this frame was
    // being processed are dropped (the simulated world moves on by as many
    // frames), so the pipeline never runs behind a queue.
    const uint64_t now = loop_.now();
    deadlineUsec_ += periodUsec_;
    if (now >= deadlineUsec_ && sim_ && config_.simLockstep) {
        // The simulated world waits: the next frame is the next tick, now.
        deadlineUsec_ = now;
    } else if (now >= deadlineUsec_) {
        const uint64_t missed = (now - deadlineUsec_) / periodUsec_ + 1;
        framesDropped_ += missed;
        if (sim_) sim_->skip(missed);
        deadlineUsec_ += missed * periodUsec_;
    }
    tick_.setTime(deadlineUsec_);
    tick_.oneshot();
}

void Daemon::onReadable(uint32_t revents) {
    if (revents & (EPOLLERR | EPOLLHUP)) {
        sourceLost(source_->describe() + ": device error or hang-up");
        return;
    }
    drivers::Frame frame;
    try {
        if (!source_->next(&frame)) {
            sourceLost(source_->describe() + ": stream ended");
            return;
        }
    } catch (const std::exception& e) {
        sourceLost(e.what());
        return;
    }
#ifdef KEYSTONE_HAVE_V4L2
    if (auto* v = dynamic_cast<drivers::V4l2Source*>(source_.get())) framesDropped_ = v->dropped();
#endif
    if (!frame.image.empty()) handleFrame(frame);
}

void Daemon::sourceLost(const std::string& why) {
    logLine(why + "; reopening");
    sourceProblem_ = why;
    cameraLost_ = true;
    setState(State::NoCamera);
    // The io source is running this callback: only stop it here, the reopen
    // timer tears it down.
    io_.disable();
    reopen_ = loop_.addTimer(loop_.now() + reopenDelayMs_ * 1000, [this](uint64_t) { onReopen(); });
    publishStatus();
}

void Daemon::onReopen() {
    io_.reset();
    source_.reset();
    cameraLost_ = false;
    openSource();
    if (source_) {
        logLine("camera back: " + source_->describe());
        // The wall may have moved while the camera was away: the tracker
        // searches afresh (the last correction stays on the projector).
        if (tracker_) tracker_->reset();
        setState(paused_ ? State::Paused : surfaceActive() ? State::Surface : State::Searching);
        startPacing();
        publishStatus();
        return;
    }
    // Back-off: a camera that stays away costs a try every few seconds,
    // not a busy loop of failing opens.
    reopenDelayMs_ = std::min(kMaxReopenDelayMs, reopenDelayMs_ * 2);
    reopen_.setTime(loop_.now() + reopenDelayMs_ * 1000);
    reopen_.oneshot();
}

void Daemon::processFrame(const drivers::Frame& frame) {
    const auto start = std::chrono::steady_clock::now();
    lastCamera_ = frame.image;
    // Queued for the worker, or dropped and counted when it is behind:
    // never encoded here.
    if (recorder_) recorder_->addFrame(frame.image);
    if (live_) liveFrame(frame);
    if (surface_.board) surfaceBoardFrame(frame);
    vision::TrackResult result;
    bool ran = false;
    if (!paused_ && tracker_ && !surfaceActive() && !live_) {
        const auto& cam = pair_->camera;
        if (frame.image.cols == cam.width && frame.image.rows == cam.height && frame.image.type() == CV_8UC3) {
            result = tracker_->process(frame.image, frame.timestamp);
            ran = true;
            frameSizeProblem_.clear();
        } else if (frameSizeProblem_.empty()) {
            frameSizeProblem_ = "camera frames are " + std::to_string(frame.image.cols) + "x" +
                                std::to_string(frame.image.rows) + ", the calibration is for " +
                                std::to_string(cam.width) + "x" + std::to_string(cam.height);
            logLine(frameSizeProblem_);
        }
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    const bool tracking = ran && result.state == vision::TrackState::Tracking && result.plane && result.correction;
    if (tracking) {
        prewarp_ = result.correction->prewarp;
        plane_ = *result.plane;
        H_cam_proj_ = result.H_cam_proj;
    }
    setState(paused_ ? State::Paused : surfaceActive() ? State::Surface : tracking ? State::Tracking : State::Searching);

    // The output: the renderer of the display pre-warps the content. Without
    // a correction yet (or without a calibration) the content is shown
    // fitted inside the green frame, so the tracker has a frame to find.
    ProjectorFrame out;
    out.content = content_->frame();
    out.buffer = content_->buffer();
    if (out.content.data != shownContent_.data || out.buffer != shownBuffer_) {
        // Holding the last frame keeps its buffer alive, so a new frame
        // never reuses its address: a pointer change is a content change.
        shownContent_ = out.content;
        shownBuffer_ = out.buffer;
        ++contentVersion_;
    }
    out.contentVersion = contentVersion_;
    out.prewarp = prewarp_;
    if (pair_) out.projectorSize = cv::Size(pair_->projector.width, pair_->projector.height);
    out.greenFramePx = config_.greenFramePx;
    surfaceFrame(out);
    liveOutput(out);
    display_->show(out);
    if (trace_) {
        if (!ran) result = vision::TrackResult{};
        nlohmann::json line =
            traceLine(frame.sequence, toString(state_), result, config_.contentWidth, config_.contentHeight, ms);
        // The frame's own time (simulated time for the rig): ties a trace
        // line to the scene's ground truth when frames were dropped.
        line["t"] = frame.timestamp;
        *trace_ << line.dump() << '\n';
        trace_->flush();
    }
    lastMs_ = ms;
    exposureInterference_ = ran && result.exposureInterference;
    brokenHistory_ = ((brokenHistory_ << 1) | (ran && result.brokenFrame ? 1u : 0u)) & 0xffu;
    ++framesProcessed_;
    ++framesThisSecond_;
    if (!ready_) {
        ready_ = true;
        notify("READY=1");
        publishStatus();
    }
}

void Daemon::onSecond() {
    const uint64_t now = loop_.now();
    const double seconds = static_cast<double>(now - secondStartUsec_) / 1e6;
    frameRate_ = seconds > 0 ? static_cast<double>(framesThisSecond_) / seconds : 0;
    framesThisSecond_ = 0;
    secondStartUsec_ = now;
    server_->broadcast({{"event", "stats"},
                        {"state", toString(state_)},
                        {"frame_rate", frameRate_},
                        {"frames_processed", framesProcessed_},
                        {"frames_dropped", framesDropped_},
                        {"ms", lastMs_},
                        {"clients", server_->clientCount()}});
    checkDrift();
    publishStatus();
    second_.setTime(now + 1000000);
    second_.oneshot();
}

void Daemon::setState(State s) {
    if (cameraAway()) s = State::NoCamera;
    if (s == state_) return;
    state_ = s;
    nlohmann::json event = {{"event", "state"}, {"state", toString(s)}, {"frame", framesProcessed_}};
    if (s == State::Tracking && plane_ && prewarp_) {
        event["plane"] = planeJson(*plane_);
        event["prewarp"] = toJson(*prewarp_);
    }
    if (server_) server_->broadcast(event);
    publishStatus();
}

void Daemon::publishStatus() {
    char fps[32];
    std::snprintf(fps, sizeof fps, "%.1f", frameRate_);
    std::string s = "STATUS=";
    if (cameraAway()) s += "waiting for camera: " + sourceProblem_;
    else if (sourceEnded_) s += std::string(toString(state_)) + ", source ended";
    else s += std::string(toString(state_)) + ", " + fps + " fps, " + std::to_string(framesProcessed_) + " frames";
    if (!pair_) s += ", uncalibrated";
    if (surface_.mode) s += ", surface mode";
    if (recorder_) s += ", recording";
    notify(s);
}

void Daemon::reload() {
    Config next;
    try {
        next = loadConfig(options_.configPath);
    } catch (const std::exception& e) {
        logLine(std::string("reload failed, keeping the running configuration: ") + e.what());
        return;
    }
    // What a restart would need is reported and left as it runs.
    const bool restartNeeded =
        next.camera != config_.camera || next.device != config_.device || next.pixelFormat != config_.pixelFormat ||
        next.replayDir != config_.replayDir || next.cameraWidth != config_.cameraWidth ||
        next.cameraHeight != config_.cameraHeight || next.calibration != config_.calibration ||
        next.scenario != config_.scenario || next.simFrames != config_.simFrames || next.simLoop != config_.simLoop ||
        next.simNoise != config_.simNoise || next.simSeed != config_.simSeed ||
        next.simLockstep != config_.simLockstep || next.display != config_.display ||
        next.renderer != config_.renderer || next.displayCard != config_.displayCard ||
        next.displayConnector != config_.displayConnector || next.displayMode != config_.displayMode ||
        next.displayPlane != config_.displayPlane ||
        next.contentWidth != config_.contentWidth || next.contentHeight != config_.contentHeight ||
        next.greenFramePx != config_.greenFramePx || next.filter != config_.filter ||
        next.stateDirectory != config_.stateDirectory || next.socketPath != config_.socketPath ||
        next.surfaceMap != config_.surfaceMap || next.surfaceMode != config_.surfaceMode ||
        next.surfaceProjectors != config_.surfaceProjectors || next.surfaceSecondConnector != config_.surfaceSecondConnector;
    if (restartNeeded) logLine("reload: camera, display, content size, tracker, state and socket settings take effect on restart");
    if (next.controls.byName != config_.controls.byName || next.controls.settleSeconds != config_.controls.settleSeconds ||
        next.controls.projectorRefreshHz != config_.controls.projectorRefreshHz || next.cameraId != config_.cameraId)
        logLine("reload: camera.controls, settle_s, projector_refresh_hz and id take effect on restart");
    // A device-paced camera's rate is the driver's: asked for again, and
    // what it took is what runs (and what recordings are labelled with).
    if (next.frameRate != config_.frameRate && source_ && source_->pollFd() >= 0) {
        bool applied = false;
#ifdef KEYSTONE_HAVE_V4L2
        if (auto* v = dynamic_cast<drivers::V4l2Source*>(source_.get())) applied = v->setFrameRate(next.frameRate);
#endif
        char said[96];
        std::snprintf(said, sizeof said, "reload: camera.frame_rate %g asked, the driver runs at %.2f", next.frameRate,
                      source_->frameRate());
        if (applied) logLine(said);
        else logLine("reload: camera.frame_rate takes effect on restart (the camera cannot change it while streaming)");
        if (!applied) next.frameRate = config_.frameRate;
    }
    if (next.content != config_.content) {
        // Opened on the worker, like a content command.
        worker_->post(
            [this, spec = next.content, w = config_.contentWidth, h = config_.contentHeight]() -> Worker::Completion {
                std::shared_ptr<Content> made;
                std::string error;
                try {
                    made = std::make_shared<Content>(spec, w, h);
                } catch (const std::exception& e) {
                    error = e.what();
                }
                return [this, made, error] {
                    if (!made) {
                        logLine("reload: content: " + error);
                        return;
                    }
                    content_ = made;
                    contentName_.clear();
                    watchContent();
                    saveState();
                };
            },
            /*reserved=*/true);
    }
    config_.content = next.content;
    config_.controlGroup = next.controlGroup;
    config_.maxClients = next.maxClients;
    config_.maxClientsPerUid = next.maxClientsPerUid;
    config_.idleTimeoutSec = next.idleTimeoutSec;
    server_->setMaxClientsPerUid(config_.maxClientsPerUid);
    server_->setIdleTimeout(config_.idleTimeoutSec);
    config_.frameRate = next.frameRate;
    config_.surfaceInnerCols = next.surfaceInnerCols;
    config_.surfaceInnerRows = next.surfaceInnerRows;
    config_.surfaceMaxRmsPx = next.surfaceMaxRmsPx;
    config_.surfaceViewerDistanceM = next.surfaceViewerDistanceM;
    config_.surfaceExtend = next.surfaceExtend;
    config_.calibrationSettleFrames = next.calibrationSettleFrames;
    config_.calibrationMaxErrorPx = next.calibrationMaxErrorPx;
    server_->setControlGroup(resolveGroup(config_.controlGroup));
    server_->setMaxClients(config_.maxClients);
    if (config_.camera != CameraKind::Replay) periodUsec_ = static_cast<uint64_t>(1e6 / config_.frameRate);
    logLine("configuration reloaded from " + options_.configPath);
}

}  // namespace keystone::daemon
