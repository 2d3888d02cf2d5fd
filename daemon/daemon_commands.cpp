// The control commands of the daemon (protocol.hpp) and its status. What
// touches a file (reading content, writing snapshots and recordings, the
// state file) runs on the worker; the command's reply is sent from the
// worker's completion, and a full worker queue is answered `busy`.
#include <bit>
#include <filesystem>

#include "daemon/daemon.hpp"
#include "daemon/dir_files.hpp"
#include "daemon/trace.hpp"
#include "drivers/files.hpp"
#include "drivers/replay_source.hpp"

namespace keystone::daemon {

namespace {

// The largest content file a client may pass (a 12 MP PNG is some 20 MiB).
constexpr size_t kMaxContentBytes = size_t{512} << 20;
// Recorded frames queued on the worker before the next ones are dropped.
constexpr size_t kRecordFramesInFlight = 3;

nlohmann::json busy() {
    return errorReply(errc::kBusy, "the daemon's file worker is full; try again shortly");
}

}  // namespace

std::optional<nlohmann::json> Daemon::handle(const Request& request, RequestContext& context) {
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
                setState(surfaceActive() ? State::Surface : tracker_ && tracker_->state() == vision::TrackState::Tracking && prewarp_ ? State::Tracking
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
            setState(surfaceActive() ? State::Surface : State::Searching);
            return okReply({{"state", toString(state_)}});
        case Command::Content:
            return setContent(request, context);
        case Command::Snapshot:
            return snapshot(request, context);
        case Command::Record:
            return record(request, context);
        case Command::Calibrate:
            if (request.calibrate == "refine") return calibrateRefine(request, context);
            if (request.calibrate != "surface") return calibrateLive(request, context);
            [[fallthrough]];
        case Command::Mode:
            return surfaceCommand(request, context);
        case Command::Subscribe:
            break;  // the server's own
    }
    return errorReply(errc::kBadRequest, "unexpected command");
}

nlohmann::json Daemon::status() const {
    nlohmann::json recording = false;
    if (recorder_)
        recording = {{"dir", recorder_->dir()}, {"frames", recorder_->frames()}, {"frames_dropped", recorder_->dropped()}};
    nlohmann::json j = {
        {"state", toString(state_)},
        {"version", KEYSTONE_VERSION},
        {"frame_rate", frameRate_},
        {"frames_processed", framesProcessed_},
        {"frames_dropped", framesDropped_},
        {"ms", lastMs_},
        {"paused", paused_},
        {"source", cameraAway() ? std::string("none") : source_->describe()},
        {"display", display_->describe()},
        {"content", contentJson(*content_, contentName_, config_.contentWidth, config_.contentHeight)},
        {"calibrated", pair_.has_value()},
        {"clients", server_ ? server_->clientCount() : 0},
        {"recording", recording},
        // Frames recordings could not keep (the worker was behind), over
        // the daemon's life: dropped rather than delaying tracking.
        {"record_frames_dropped", recordDropped_ + (recorder_ ? recorder_->dropped() : 0)},
        {"worker_jobs", worker_ ? worker_->pending() : 0},
    };
    if (!cameraAway() && !source_->report().is_null()) j["camera"] = source_->report();
    if (!sourceProblem_.empty()) j["source_error"] = sourceProblem_;
    if (sourceEnded_) j["source_ended"] = true;
    if (!calibrationProblem_.empty()) j["calibration_error"] = calibrationProblem_;
    if (!stateProblem_.empty()) j["state_error"] = stateProblem_;
    if (!frameSizeProblem_.empty()) j["frame_size_error"] = frameSizeProblem_;
    surfaceStatus(j);
    liveStatus(j);
    driftStatus(j);
    if (frameErrors_) j["frame_errors"] = {{"count", frameErrors_}, {"last", frameErrorText_}};
    // The camera's exposure beats against the projector's colour sequence
    // (green seen in bands of rows): a longer exposure, or one a multiple of
    // the projector's cycle, removes it.
    if (exposureInterference_) j["exposure_interference"] = true;
    // The green frame runs over the edge of the wall onto a surface behind
    // it (vision/planar/broken_frame.hpp) on half the last 8 frames: no
    // plane is right for it, so it neither locks nor drives the picture.
    // Moving the projector so the whole frame is on the wall ends it.
    if (std::popcount(brokenHistory_) >= 4) j["broken_frame"] = true;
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

std::optional<nlohmann::json> Daemon::clientTarget(const Request& request, RequestContext& context, bool directory,
                                                   std::shared_ptr<drivers::UniqueFd>* fd, std::string* path) const {
    if (request.passedFd) {
        const std::string problem = directory ? checkPassedDirectory(context.fd.get(), context.peer)
                                    : request.content.kind == ContentKind::Capture && request.command == Command::Content
                                        ? checkPassedDevice(context.fd.get())
                                        : checkPassedFile(context.fd.get());
        if (!problem.empty()) return errorReply(errc::kPermissionDenied, problem);
        *fd = std::make_shared<drivers::UniqueFd>(std::move(context.fd));
        return std::nullopt;
    }
    // A path alone would be opened with the daemon's rights, not the
    // client's: only those whose rights they are may name one.
    if (!context.peer.privileged())
        return errorReply(errc::kPermissionDenied,
                          "a path alone is taken from root and the daemon's own user only; pass the file or "
                          "directory as a descriptor (\"fd\": true; keystonectl does)");
    *path = clientPath(directory ? request.dir : request.content.value);
    return std::nullopt;
}

std::optional<nlohmann::json> Daemon::setContent(const Request& request, RequestContext& context) {
    const int width = config_.contentWidth, height = config_.contentHeight;
    if (request.content.kind == ContentKind::Pattern) {
        try {
            content_ = std::make_shared<Content>(request.content, width, height);
            watchContent();
        } catch (const std::exception& e) {
            return errorReply(errc::kFailed, e.what());
        }
        contentName_.clear();
        saveState();
        return okReply({{"content", contentJson(*content_, contentName_, width, height)}});
    }
    std::shared_ptr<drivers::UniqueFd> fd;
    std::string path;
    if (auto refusal = clientTarget(request, context, false, &fd, &path)) return refusal;
    if (request.content.kind == ContentKind::Capture)
        return setCapture(request.content, fd, fd ? request.content.value : path, context.client);
    ContentSpec spec = request.content;
    const std::string name = fd ? request.content.value : std::string();
    // A passed file is copied into the state directory: the daemon shows
    // it again after a restart without opening a path of the client's.
    const std::string copy =
        statePath(config_, request.content.kind == ContentKind::Image ? "content-image" : "content-video");
    if (!fd) spec.value = path;
    const uint64_t client = context.client;
    auto job = [this, spec, fd, copy, name, width, height, client]() -> Worker::Completion {
        std::shared_ptr<Content> made;
        std::string error;
        try {
            ContentSpec opened = spec;
            if (fd) {
                // Staged beside the copy in use: a bad file replaces nothing.
                const std::string staged = copy + ".new";
                drivers::writeFileAtomic(staged, readAll(fd->get(), kMaxContentBytes, name));
                opened.value = staged;
                made = std::make_shared<Content>(opened, width, height);
                // A video keeps reading the same file under its new name.
                std::filesystem::rename(staged, copy);
                made->moved(copy);
            } else {
                made = std::make_shared<Content>(opened, width, height);
            }
        } catch (const std::exception& e) {
            error = name.empty() ? e.what() : "Failed to use " + name + ": " + e.what();
            made.reset();
        }
        return [this, made, error, name, client, width, height] {
            if (!made) {
                server_->reply(client, errorReply(errc::kFailed, error));
                return;
            }
            std::shared_ptr<Content> old = std::move(content_);
            content_ = made;
            contentName_ = name;
            watchContent();
            saveState();
            server_->reply(client, okReply({{"content", contentJson(*content_, contentName_, width, height)}}));
            // A video's decoder thread is joined off the loop.
            if (old) worker_->post([old]() mutable -> Worker::Completion { old.reset(); return {}; }, true);
        };
    };
    if (!worker_->post(std::move(job))) return busy();
    return std::nullopt;
}

std::optional<nlohmann::json> Daemon::snapshot(const Request& request, RequestContext& context) {
    if (lastCamera_.empty()) return errorReply(errc::kFailed, "no camera frame yet");
    std::shared_ptr<drivers::UniqueFd> fd;
    std::string path;
    if (auto refusal = clientTarget(request, context, true, &fd, &path)) return refusal;
    const std::string label = fd ? request.dir : path;
    // Copies: the worker encodes them while the loop goes on.
    const cv::Mat camera = lastCamera_.clone();
    const cv::Mat output = display_->snapshot().clone();
    // The second projector's output, where there is one (output.1.png).
    const cv::Mat second = surface_.second ? surface_.second->snapshot().clone() : cv::Mat();
    const uint64_t frame = framesProcessed_;
    const uint64_t client = context.client;
    auto job = [this, fd, path, label, camera, output, second, frame, client]() -> Worker::Completion {
        std::string error;
        try {
            const drivers::UniqueFd opened = fd ? drivers::UniqueFd() : openDirectoryPath(path);
            writeSnapshot(fd ? fd->get() : opened.get(), label, camera, output, second);
        } catch (const std::exception& e) {
            error = e.what();
        }
        return [this, error, label, hasOutput = !output.empty(), hasSecond = !second.empty(), frame, client] {
            if (!error.empty()) {
                server_->reply(client, errorReply(errc::kFailed, error));
                return;
            }
            nlohmann::json files = {label + "/camera.png"};
            if (hasOutput) files.push_back(label + "/output.png");
            if (hasSecond) files.push_back(label + "/output.1.png");
            server_->reply(client, okReply({{"dir", label}, {"files", files}, {"frame", frame}}));
        };
    };
    if (!worker_->post(std::move(job))) return busy();
    return std::nullopt;
}

std::optional<nlohmann::json> Daemon::record(const Request& request, RequestContext& context) {
    if (request.recordStart) return startRecording(request, context);
    if (!recorder_) return errorReply(errc::kFailed, "not recording");
    const std::string dir = recorder_->dir();
    const uint64_t client = context.client;
    // The reply waits for the worker's flush and syncfs, and says when a
    // frame or the sync failed; the loop goes on meanwhile.
    recorder_->stop([this, dir, client](uint64_t frames, const std::optional<std::string>& error) {
        if (error) {
            server_->reply(client, errorReply(errc::kFailed, "recording to " + dir + " (" + std::to_string(frames) +
                                                                 " frames written): " + *error));
            return;
        }
        server_->reply(client, okReply({{"recording", false}, {"dir", dir}, {"frames", frames}}));
    });
    recordDropped_ += recorder_->dropped();
    recorder_.reset();
    publishStatus();
    return std::nullopt;
}

std::optional<nlohmann::json> Daemon::startRecording(const Request& request, RequestContext& context) {
    if (recorder_) return errorReply(errc::kFailed, "already recording to " + recorder_->dir());
    if (!pair_) return errorReply(errc::kFailed, "no calibration: a scene directory needs one");
    std::shared_ptr<drivers::UniqueFd> fd;
    std::string path;
    if (auto refusal = clientTarget(request, context, true, &fd, &path)) return refusal;
    const std::string label = fd ? request.dir : path;
    drivers::SceneInfo scene;
    scene.frameRate = config_.camera == CameraKind::Replay
                          ? dynamic_cast<drivers::ReplaySource&>(*source_).scene().frameRate
                          : config_.frameRate;
    // The rate the camera runs at, when it says, not the one asked for.
    if (source_ && source_->frameRate() > 0) scene.frameRate = source_->frameRate();
    scene.greenFramePx = config_.greenFramePx;
    scene.contentWidth = config_.contentWidth;
    scene.contentHeight = config_.contentHeight;
    const vision::ProCamPair pair = *pair_;
    const uint64_t client = context.client;
    auto job = [this, fd, path, label, scene, pair, client]() -> Worker::Completion {
        std::shared_ptr<drivers::UniqueFd> dir = fd;
        std::string error;
        try {
            if (!dir) {
                std::error_code ec;
                if (std::filesystem::exists(path, ec) && !std::filesystem::is_directory(path, ec))
                    throw std::runtime_error("Failed to record to " + path + ": exists and is not a directory");
                dir = std::make_shared<drivers::UniqueFd>(openDirectoryPath(path));
            }
            prepareSceneDirectory(dir->get(), label, pair, scene);
        } catch (const std::exception& e) {
            error = e.what();
        }
        return [this, dir, error, label, client] {
            if (!error.empty()) {
                server_->reply(client, errorReply(errc::kFailed, error));
                return;
            }
            if (recorder_) {
                server_->reply(client, errorReply(errc::kFailed, "already recording to " + recorder_->dir()));
                return;
            }
            try {
                recorder_ = std::make_unique<Recorder>(*worker_, dir, label, kRecordFramesInFlight,
                                                       [this](const std::string& why) { stopRecording(why); });
            } catch (const std::exception& e) {
                server_->reply(client, errorReply(errc::kFailed, e.what()));
                return;
            }
            publishStatus();
            server_->reply(client, okReply({{"recording", true}, {"dir", label}}));
        };
    };
    if (!worker_->post(std::move(job))) return busy();
    return std::nullopt;
}

void Daemon::stopRecording(const std::string& why) {
    if (!recorder_) return;
    const std::string dir = recorder_->dir();
    recorder_->stop([this, dir, why](uint64_t frames, const std::optional<std::string>& error) {
        std::fprintf(stderr, "keystoned: recording to %s stopped after %llu frames: %s%s\n", dir.c_str(),
                     static_cast<unsigned long long>(frames), why.c_str(), error && *error != why ? ("; " + *error).c_str() : "");
        if (server_)
            server_->broadcast({{"event", "recording_stopped"}, {"dir", dir}, {"frames", frames}, {"reason", why}});
    });
    recordDropped_ += recorder_->dropped();
    recorder_.reset();
    publishStatus();
}

std::string Daemon::clientPath(const std::string& path) const {
    // Relative paths are taken in the state directory: the daemon's working
    // directory means nothing to a client.
    return statePath(config_, path);
}

}  // namespace keystone::daemon
