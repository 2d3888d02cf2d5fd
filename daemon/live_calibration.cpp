// `calibrate projector` and `calibrate abort` (daemon/live_calibration.hpp);
// the Gray code's own part is daemon/live_graycode_calibration.cpp.
#include "daemon/live_calibration.hpp"

#include <cmath>
#include <cstdio>

#include "daemon/daemon.hpp"
#include "daemon/dir_files.hpp"
#include "daemon/trace.hpp"
#include "drivers/calibration_store.hpp"
#include "drivers/camera_keys.hpp"
#include "vision/procam_captures.hpp"

#include <opencv2/imgcodecs.hpp>

namespace keystone::daemon {

namespace {

void logLine(const std::string& line) { std::fprintf(stderr, "keystoned: %s\n", line.c_str()); }

nlohmann::json event(const std::string& what, const std::string& stage) {
    return {{"event", "calibration"}, {"what", what}, {"stage", stage}};
}

nlohmann::json matrixJson(const Eigen::MatrixXd& m) {
    nlohmann::json a = nlohmann::json::array();
    for (int r = 0; r < m.rows(); ++r)
        for (int c = 0; c < m.cols(); ++c) a.push_back(m(r, c));
    return a;
}

}  // namespace

vision::CrossGrid crossGridFor(int width, int height) {
    vision::CrossGrid g;
    const double s = width / 854.0;
    g.width = width;
    g.height = height;
    g.marginPx = 30 * s;
    g.armPx = std::max(4, static_cast<int>(std::lround(9 * s)));
    g.thicknessPx = std::max(2, static_cast<int>(std::lround(4 * s)));
    return g;
}

nlohmann::json procamSolutionJson(const vision::ProCamSolution& s) {
    return {
        {"method", "crosses"},
        {"poses", s.views},
        {"points", s.points},
        {"outliers", s.outliers},
        {"held_out", s.heldOut},
        {"held_out_mean_px", s.heldOutMeanPx},
        {"held_out_rms_px", s.heldOutRmsPx},
        {"held_out_max_px", s.heldOutMaxPx},
        {"fit_rms_camera_px", s.fitRmsCameraPx},
        {"view_rms_camera_px", s.viewRmsCameraPx},
        {"projector_matrix", matrixJson(s.pair.projector.K)},
        {"R", matrixJson(s.pair.R)},
        {"t", matrixJson(s.pair.t)},
        {"G", matrixJson(s.G)},
    };
}

nlohmann::json grayCodeSolutionJson(const vision::GrayCodeSolution& s) {
    return {
        {"method", "graycode"},
        {"poses", s.views},
        {"points", s.points},
        {"held_out", s.heldOut},
        {"held_out_mean_px", s.heldOutMeanPx},
        {"held_out_rms_px", s.heldOutRmsPx},
        {"held_out_max_px", s.heldOutMaxPx},
        {"projector_rms_px", s.projectorRmsPx},
        {"stereo_rms_px", s.stereoRmsPx},
        {"fit_rms_px", s.fitRmsPx},
        {"projector_matrix", matrixJson(s.pair.projector.K)},
        {"R", matrixJson(s.pair.R)},
        {"t", matrixJson(s.pair.t)},
        {"G", matrixJson(s.G)},
    };
}

void writeProjectorRecording(int dirFd, const std::string& label, const std::vector<std::vector<cv::Mat>>& frames,
                             const std::string& procamYml) {
    for (size_t p = 0; p < frames.size(); ++p)
        for (size_t f = 0; f < frames[p].size(); ++f) {
            std::vector<uchar> png;
            if (!cv::imencode(".png", frames[p][f], png))
                throw std::runtime_error("Failed to encode a frame for " + label);
            writeAtAtomic(dirFd, vision::procamFrameName(static_cast<int>(p), static_cast<int>(f)),
                          std::string_view(reinterpret_cast<const char*>(png.data()), png.size()), label, false);
        }
    writeAtAtomic(dirFd, "procam.yml", procamYml, label);
    syncDirectory(dirFd, label);
}

std::string heldOutRefusal(const char* points, double meanPx, double maxError) {
    if (meanPx <= maxError) return {};
    char line[160];
    std::snprintf(line, sizeof line,
                  "held-out %s back-project %.3f px off on average, above calibration.max_error_px %.3f", points,
                  meanPx, maxError);
    return line;
}

nlohmann::json projectorStepEvent(const vision::ProCamStep& step, const vision::ProjectorSession& session) {
    static const char* const kStages[] = {"none",         "guidance", "capturing", "pose_taken",
                                          "pose_dropped", "complete", "captured"};
    nlohmann::json e = event("projector", kStages[static_cast<int>(step.event)]);
    e["message"] = step.message;
    e["poses"] = session.poses();
    e["missing"] = session.missing();
    return e;
}

std::optional<nlohmann::json> Daemon::calibrateLive(const Request& request, RequestContext& context) {
    if (request.calibrate == "abort") {
        if (!live_ && surface_.pattern) return abortSurfaceCalibration();
        if (!live_) return errorReply(errc::kFailed, "no calibration is running");
        if (live_->solving)
            return errorReply(errc::kFailed, "the " + live_->what + " calibration is being solved; it ends shortly");
        const std::string what = live_->what;
        const uint64_t waiting = live_->client;
        live_.reset();
        logLine("calibrate " + what + ": aborted");
        server_->broadcast(event(what, "aborted"));
        server_->reply(waiting, errorReply(errc::kFailed, "calibrate " + what + ": aborted; the calibration in use is kept"));
        return okReply({{"aborted", what}});
    }
    if (live_) return errorReply(errc::kFailed, "a " + live_->what + " calibration is already running");
    if (surface_.pattern) return errorReply(errc::kFailed, "a surface calibration is running; try again after it");
    const bool camera = request.calibrate == "camera";
    if (!camera && !pair_ && !cameraOnly_)
        return errorReply(errc::kFailed, "calibrate projector needs the camera's intrinsics, and there is no "
                                         "calibration: make one with keystonectl calibrate camera first");
    if (!source_) return errorReply(errc::kFailed, "no camera: " + sourceProblem_);
    if (camera && lastCamera_.empty())
        return errorReply(errc::kFailed, "no camera frame yet; try again in a moment");
    // The crosses fill the projector image the pair is for; a new board's
    // is the display's.
    const cv::Size projector = pair_ ? cv::Size(pair_->projector.width, pair_->projector.height)
                                     : display_->snapshot().size();
    if (projector.empty() && !camera)
        return errorReply(errc::kFailed, "the projector's size is not known yet (nothing shown); try again");
    auto live = std::make_unique<LiveCalibration>();
    live->what = request.calibrate;
    live->client = context.client;
    if (!request.dir.empty()) {
        std::string path;
        if (auto refusal = clientTarget(request, context, true, &live->recordDir, &path)) return refusal;
        live->recordLabel = live->recordDir ? request.dir : path;
        if (!live->recordDir) {
            try {
                live->recordDir = std::make_shared<drivers::UniqueFd>(openDirectoryPath(path));
            } catch (const std::exception& e) {
                return errorReply(errc::kFailed, e.what());
            }
        }
    }
    if (camera) {
        if (!projector.empty()) live->dark = cv::Mat(projector, CV_8UC3, cv::Scalar::all(0));
        return startLiveCamera(request, context, std::move(live));
    }
    if (request.method == "graycode") return startLiveGrayCode(request, std::move(live), projector);
    vision::ProCamSessionOptions o;
    o.settleFrames = config_.calibrationSettleFrames;
    // Eight poses at least, whatever the coverage: on a 320x240 camera six
    // leave R some 0.09 degrees off, eight 0.05 (the simulated session).
    o.minPoses = 8;
    o.keepFrames = live->recordDir != nullptr;
    const vision::CrossGrid grid = crossGridFor(projector.width, projector.height);
    live->procam = std::make_unique<vision::ProCamSession>(pair_ ? pair_->camera : *cameraOnly_, grid,
                                                           Eigen::Vector2d(request.cardWidth, request.cardHeight), o);
    live_ = std::move(live);
    // On the simulated rig the person starts the card session's poses now,
    // as a person starts when asked: the poses the calibration sees do not
    // then depend on how long the daemon ran before.
    if (sim_) sim_->restartScript();
    nlohmann::json e = event("projector", "started");
    e["method"] = "crosses";
    e["card"] = {request.cardWidth, request.cardHeight};
    e["crosses"] = grid.count();
    e["message"] = live_->procam->guidance();
    e["missing"] = live_->procam->missing();
    server_->broadcast(e);
    char line[96];
    std::snprintf(line, sizeof line, "calibrate projector: started, card %g x %g m", request.cardWidth,
                  request.cardHeight);
    logLine(line);
    return std::nullopt;
}

void Daemon::liveFrame(const drivers::Frame& frame) {
    if (live_ && !live_->solving && live_->camera) liveCameraFrame(frame);
    vision::ProjectorSession* session = live_ ? live_->projector() : nullptr;
    if (!session || live_->solving) return;
    const auto& cam = session->camera();
    if (frame.image.cols != cam.width || frame.image.rows != cam.height || frame.image.type() != CV_8UC3) return;
    ++live_->frames;
    const vision::ProCamStep step = session->onFrame(frame.image);
    if (step.event == vision::ProCamEvent::None) return;
    server_->broadcast(projectorStepEvent(step, *session));
    if (step.event == vision::ProCamEvent::Captured) liveGrayCodeCaptured();
    if (step.event == vision::ProCamEvent::Complete) solveLive();
}

bool Daemon::liveOutput(ProjectorFrame& out) {
    if (live_ && live_->camera && !live_->dark.empty()) {
        // Dark while the camera is calibrated: the picture would paint
        // over the printed board.
        showUnwarped(live_->dark, out);
        out.map.reset();
        return true;
    }
    if (!live_ || live_->solving || !live_->projector()) return false;
    showUnwarped(live_->projector()->pattern(), out);
    out.map.reset();
    return true;
}

void Daemon::liveStatus(nlohmann::json& j) const {
    if (!live_) return;
    j["calibrating"] = live_->what;
    nlohmann::json p = {{"what", live_->what}, {"solving", live_->solving}, {"frames", live_->frames}};
    if (const vision::ProjectorSession* session = live_->projector()) {
        p["method"] = live_->method();
        p["poses"] = session->poses();
        p["guidance"] = session->guidance();
        p["missing"] = session->missing();
    }
    if (live_->camera) {
        p["views"] = live_->camera->viewCount();
        p["guidance"] = live_->camera->guidance();
        p["missing"] = live_->camera->missing();
    }
    j["calibration_progress"] = p;
}

void Daemon::solveLive() {
    if (live_->graycode) return solveLiveGrayCode();
    live_->solving = true;
    server_->broadcast(event(live_->what, "solving"));
    const vision::CameraModel camera = live_->procam->camera();
    const vision::CrossGrid grid = live_->procam->grid();
    const Eigen::Vector2d card = live_->procam->cardSize();
    const std::vector<vision::ProCamView> views = live_->procam->views();
    const std::vector<std::vector<cv::Mat>> frames = live_->procam->frames();
    const std::shared_ptr<drivers::UniqueFd> recordDir = live_->recordDir;
    const std::string recordLabel = live_->recordLabel;
    const double maxError = config_.calibrationMaxErrorPx;
    const std::string path = statePath(config_, config_.calibration);
    const uint64_t client = live_->client;
    auto job = [this, camera, grid, card, views, frames, recordDir, recordLabel, maxError, path,
                client]() -> Worker::Completion {
        std::string error;
        std::optional<vision::ProCamSolution> solution;
        try {
            if (recordDir) {
                // The session first: a failed solve is worth a look offline.
                vision::ProCamRecording rec{camera, grid, card, static_cast<int>(frames.size())};
                writeProjectorRecording(recordDir->get(), recordLabel, frames, vision::serializeProCamRecording(rec));
            }
            std::string why;
            solution = vision::solveProCam(camera, grid, card, views, {}, &why);
            if (!solution)
                error = why;
            else
                error = heldOutRefusal("crosses", solution->heldOutMeanPx, maxError);
            if (error.empty()) drivers::savePairKeys(path, solution->pair);
        } catch (const std::exception& e) {
            error = e.what();
        }
        return [this, solution, error, path, client, recordLabel] {
            const std::string what = live_ ? live_->what : std::string("projector");
            live_.reset();
            if (!error.empty()) {
                liveFailed(client, what, event(what, "failed"), error);
                return;
            }
            liveAdopt(solution->pair);
            nlohmann::json figures = procamSolutionJson(*solution);
            figures["file"] = path;
            if (!recordLabel.empty()) figures["recorded"] = recordLabel;
            char line[200];
            std::snprintf(line, sizeof line,
                          "calibrate projector: %d poses, %d crosses; held-out back-projection %.3f px mean, %.3f px "
                          "max; stored in ",
                          solution->views, solution->points, solution->heldOutMeanPx, solution->heldOutMaxPx);
            liveStored(client, event(what, "stored"), std::move(figures), line + path);
        };
    };
    if (!worker_->post(std::move(job), /*reserved=*/true)) liveWorkerFull(client, "projector");
}

void Daemon::liveAdopt(const vision::ProCamPair& pair) {
    pair_ = pair;
    cameraOnly_.reset();
    calibrationProblem_.clear();
    calibrationUnreadable_ = false;
    startTracker();
    prewarp_.reset();
    plane_.reset();
}

void Daemon::liveFailed(uint64_t client, const std::string& what, nlohmann::json failedEvent,
                        const std::string& error) {
    failedEvent["reason"] = error;
    server_->broadcast(failedEvent);
    const std::string message = "calibrate " + what + ": " + error + "; the calibration in use is kept";
    logLine(message);
    server_->reply(client, errorReply(errc::kFailed, message));
}

void Daemon::liveStored(uint64_t client, nlohmann::json storedEvent, nlohmann::json figures,
                        const std::string& logText) {
    logLine(logText);
    storedEvent.update(figures);
    server_->broadcast(storedEvent);
    setState(paused_ ? State::Paused : surfaceActive() ? State::Surface : State::Searching);
    publishStatus();
    server_->reply(client, okReply(std::move(figures)));
}

void Daemon::liveWorkerFull(uint64_t client, const std::string& what) {
    live_.reset();
    server_->reply(client, errorReply(errc::kBusy, "calibrate " + what +
                                                       ": the daemon's worker is full; the calibration in use is kept"));
}

}  // namespace keystone::daemon
