// The control commands of the daemon (protocol.hpp) and its status.
#include <filesystem>

#include "daemon/daemon.hpp"
#include "daemon/trace.hpp"
#include "drivers/replay_source.hpp"

namespace keystone::daemon {

namespace {

nlohmann::json contentJson(const Content& c, int width, int height) {
    return {{"kind", toString(c.spec().kind)}, {"value", c.spec().value}, {"size", {width, height}}};
}

}  // namespace

nlohmann::json Daemon::handle(const Request& request) {
    switch (request.command) {
        case Command::Status:
            return status();
        case Command::Pause:
            if (!paused_) {
                paused_ = true;
                setState(State::Paused);
                saveState();
            }
            return okReply({{"state", toString(state_)}});
        case Command::Resume:
            if (paused_) {
                // Back to the tracker, whose lock (if it had one) carries on;
                // the next frame tells whether it still holds.
                paused_ = false;
                setState(tracker_ && tracker_->state() == vision::TrackState::Tracking && prewarp_ ? State::Tracking
                                                                                                   : State::Searching);
                saveState();
            }
            return okReply({{"state", toString(state_)}});
        case Command::Recalibrate:
            if (tracker_) tracker_->reset();
            prewarp_.reset();
            plane_.reset();
            if (paused_) {
                paused_ = false;
                saveState();
            }
            setState(State::Searching);
            return okReply({{"state", toString(state_)}});
        case Command::Content:
            return setContent(request.content);
        case Command::Snapshot:
            return snapshot(clientPath(request.dir));
        case Command::Record:
            return record(request);
        case Command::Subscribe:
            break;  // the server's own
    }
    return errorReply(errc::kBadRequest, "unexpected command");
}

nlohmann::json Daemon::status() const {
    nlohmann::json j = {
        {"state", toString(state_)},
        {"frame_rate", frameRate_},
        {"frames_processed", framesProcessed_},
        {"frames_dropped", framesDropped_},
        {"ms", lastMs_},
        {"paused", paused_},
        {"source", source_ ? source_->describe() : std::string("none")},
        {"display", display_->describe()},
        {"content", contentJson(*content_, config_.contentWidth, config_.contentHeight)},
        {"calibrated", pair_.has_value()},
        {"clients", server_ ? server_->clientCount() : 0},
        {"recording", recorder_ ? nlohmann::json{{"dir", recorder_->dir()}, {"frames", recorder_->frames()}}
                                : nlohmann::json(false)},
    };
    if (!sourceProblem_.empty()) j["source_error"] = sourceProblem_;
    if (sourceEnded_) j["source_ended"] = true;
    if (!calibrationProblem_.empty()) j["calibration_error"] = calibrationProblem_;
    if (!frameSizeProblem_.empty()) j["frame_size_error"] = frameSizeProblem_;
    // The camera's exposure beats against the projector's colour sequence
    // (green seen in bands of rows): a longer exposure, or one a multiple of
    // the projector's cycle, removes it.
    if (exposureInterference_) j["exposure_interference"] = true;
    // Tracking: the live plane and pre-warp. Paused: the correction being
    // held. Searching: none (what is projected is the last good one, if any,
    // but it no longer describes the wall).
    if ((state_ == State::Tracking || state_ == State::Paused) && plane_ && prewarp_) {
        j["plane"] = {{"n", {plane_->n.x(), plane_->n.y(), plane_->n.z()}}, {"d", plane_->d}};
        j["H_cam_proj"] = toJson(H_cam_proj_);
        j["prewarp"] = toJson(*prewarp_);
    }
    return okReply(std::move(j));
}

nlohmann::json Daemon::setContent(const ContentSpec& spec) {
    ContentSpec resolved = spec;
    if (spec.kind != ContentKind::Pattern) resolved.value = clientPath(spec.value);
    try {
        // Opened first: a bad file leaves the current content on screen.
        content_ = std::make_unique<Content>(resolved, config_.contentWidth, config_.contentHeight);
    } catch (const std::exception& e) {
        return errorReply(errc::kFailed, e.what());
    }
    saveState();
    return okReply({{"content", contentJson(*content_, config_.contentWidth, config_.contentHeight)}});
}

nlohmann::json Daemon::snapshot(const std::string& dir) {
    if (lastCamera_.empty()) return errorReply(errc::kFailed, "no camera frame yet");
    const cv::Mat output = display_->snapshot();
    try {
        writeSnapshot(dir, lastCamera_, output);
    } catch (const std::exception& e) {
        return errorReply(errc::kFailed, e.what());
    }
    nlohmann::json files = {dir + "/camera.png"};
    if (!output.empty()) files.push_back(dir + "/output.png");
    return okReply({{"dir", dir}, {"files", files}, {"frame", framesProcessed_}});
}

nlohmann::json Daemon::record(const Request& request) {
    if (!request.recordStart) {
        if (!recorder_) return errorReply(errc::kFailed, "not recording");
        const std::string dir = recorder_->dir();
        const uint64_t frames = recorder_->stop();
        recorder_.reset();
        publishStatus();
        return okReply({{"recording", false}, {"dir", dir}, {"frames", frames}});
    }
    if (recorder_) return errorReply(errc::kFailed, "already recording to " + recorder_->dir());
    if (!pair_) return errorReply(errc::kFailed, "no calibration: a scene directory needs one");
    drivers::SceneInfo scene;
    scene.frameRate = config_.camera == CameraKind::Replay
                          ? dynamic_cast<drivers::ReplaySource&>(*source_).scene().frameRate
                          : config_.frameRate;
    scene.greenFramePx = config_.greenFramePx;
    scene.contentWidth = config_.contentWidth;
    scene.contentHeight = config_.contentHeight;
    const std::string dir = clientPath(request.dir);
    try {
        recorder_ = std::make_unique<Recorder>(dir, *pair_, scene);
    } catch (const std::exception& e) {
        return errorReply(errc::kFailed, e.what());
    }
    publishStatus();
    return okReply({{"recording", true}, {"dir", dir}});
}

void Daemon::stopRecording(const std::string& why) {
    const std::string dir = recorder_->dir();
    const uint64_t frames = recorder_->stop();
    recorder_.reset();
    std::fprintf(stderr, "keystoned: recording to %s stopped after %llu frames: %s\n", dir.c_str(),
                 static_cast<unsigned long long>(frames), why.c_str());
    if (server_)
        server_->broadcast({{"event", "recording_stopped"}, {"dir", dir}, {"frames", frames}, {"reason", why}});
}

std::string Daemon::clientPath(const std::string& path) const {
    // Relative paths are taken in the state directory: the daemon's working
    // directory means nothing to a client.
    return statePath(config_, path);
}

}  // namespace keystone::daemon
