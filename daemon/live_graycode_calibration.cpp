// `calibrate projector` with the Gray code over a printed board
// (daemon/live_calibration.hpp): the daemon drives vision's
// GrayCodeSession as it drives the crosses' ProCamSession (the frames, the
// patterns shown, the events and status are daemon/live_calibration.cpp's,
// for both); what is the Gray code's own is here: each pose captured is
// decoded on the worker (some 20-40 ms a pose, longer than a frame) and
// handed back to the session, which keeps it and says when the poses are
// enough; the solve (vision/graycode_solve.hpp) on the worker, the
// recording in vision/graycode_captures.hpp's layout, calibration.yml
// written atomically and tracking resumed with the new pair.
#include <cstdio>

#include "daemon/daemon.hpp"
#include "drivers/calibration_store.hpp"
#include "drivers/camera_keys.hpp"
#include "vision/graycode_captures.hpp"

namespace keystone::daemon {

namespace {

void logLine(const std::string& line) { std::fprintf(stderr, "keystoned: %s\n", line.c_str()); }

nlohmann::json event(const std::string& stage) {
    return {{"event", "calibration"}, {"what", "projector"}, {"stage", stage}};
}

uint64_t nextSessionId() {
    static uint64_t id = 0;
    return ++id;
}

}  // namespace

std::optional<nlohmann::json> Daemon::startLiveGrayCode(const Request& request, std::unique_ptr<LiveCalibration> live,
                                                        cv::Size projector) {
    vision::GrayCodeOptions code;
    code.width = projector.width;
    code.height = projector.height;
    vision::GrayCodeSessionOptions o;
    o.settleFrames = config_.calibrationSettleFrames;
    // Eight poses at least, as for the crosses (vision/graycode_session.hpp
    // wants the coverage too).
    o.minPoses = 8;
    const vision::BoardSpec board{{request.innerCols, request.innerRows}, request.squareMetres};
    try {
        live->graycode =
            std::make_unique<vision::GrayCodeSession>(pair_ ? pair_->camera : *cameraOnly_, board, code, o);
    } catch (const std::exception& e) {
        return errorReply(errc::kBadRequest, std::string("calibrate projector: ") + e.what());
    }
    live->id = nextSessionId();
    live_ = std::move(live);
    // As for the crosses: the simulated person starts the poses now.
    if (sim_) sim_->restartScript();
    nlohmann::json e = event("started");
    e["method"] = "graycode";
    e["inner"] = {board.inner.width, board.inner.height};
    e["square"] = board.squareMetres;
    e["frames_per_pose"] = code.frameCount();
    e["message"] = live_->graycode->guidance();
    e["missing"] = live_->graycode->missing();
    server_->broadcast(e);
    char line[128];
    std::snprintf(line, sizeof line, "calibrate projector: started, Gray code over a %dx%d board of %g m squares",
                  board.inner.width, board.inner.height, board.squareMetres);
    logLine(line);
    return std::nullopt;
}

void Daemon::liveGrayCodeCaptured() {
    auto frames = std::make_shared<std::vector<cv::Mat>>(live_->graycode->takeFrames());
    const vision::CameraModel camera = live_->graycode->camera();
    const vision::BoardSpec board = live_->graycode->board();
    const vision::GrayCodeOptions code = live_->graycode->code();
    const uint64_t id = live_->id;
    auto job = [this, frames, camera, board, code, id]() -> Worker::Completion {
        std::optional<vision::GrayCodeView> view;
        try {
            view = vision::grayCodeView(*frames, camera, board, code);
        } catch (const std::exception& e) {
            logLine(std::string("calibrate projector: a pose could not be decoded: ") + e.what());
        }
        return [this, id, view, frames] { liveGrayCodeDecoded(id, view, frames); };
    };
    if (worker_->post(std::move(job), /*reserved=*/true)) return;
    // The worker is full: decoded here, a frame's time or two late.
    std::optional<vision::GrayCodeView> view;
    try {
        view = vision::grayCodeView(*frames, camera, board, code);
    } catch (const std::exception&) {
    }
    liveGrayCodeDecoded(id, view, frames);
}

void Daemon::liveGrayCodeDecoded(uint64_t session, const std::optional<vision::GrayCodeView>& view,
                                 std::shared_ptr<std::vector<cv::Mat>> frames) {
    // Aborted, or solving already with the poses it had.
    if (!live_ || !live_->graycode || live_->id != session || live_->solving) return;
    const vision::ProCamStep step = live_->graycode->addView(view);
    if (step.event == vision::ProCamEvent::None) return;
    const bool kept = step.event == vision::ProCamEvent::PoseTaken || step.event == vision::ProCamEvent::Complete;
    if (kept && live_->recordDir) live_->keptFrames.push_back(std::move(*frames));
    server_->broadcast(projectorStepEvent(step, *live_->graycode));
    if (step.event == vision::ProCamEvent::Complete) solveLive();
}

void Daemon::solveLiveGrayCode() {
    live_->solving = true;
    server_->broadcast(event("solving"));
    const vision::GrayCodeSession& session = *live_->graycode;
    const vision::CameraModel camera = session.camera();
    const vision::BoardSpec board = session.board();
    const vision::GrayCodeOptions code = session.code();
    const std::vector<vision::GrayCodeView> views = session.views();
    auto frames = std::make_shared<std::vector<std::vector<cv::Mat>>>(std::move(live_->keptFrames));
    const std::shared_ptr<drivers::UniqueFd> recordDir = live_->recordDir;
    const std::string recordLabel = live_->recordLabel;
    const double maxError = config_.calibrationMaxErrorPx;
    const std::string path = statePath(config_, config_.calibration);
    const uint64_t client = live_->client;
    auto job = [this, camera, board, code, views, frames, recordDir, recordLabel, maxError, path,
                client]() -> Worker::Completion {
        std::string error;
        std::optional<vision::GrayCodeSolution> solution;
        try {
            if (recordDir) {
                // The session first: a failed solve is worth a look offline.
                const vision::GrayCodeRecording rec{camera, board, code, static_cast<int>(frames->size())};
                writeProjectorRecording(recordDir->get(), recordLabel, *frames,
                                        vision::serializeGrayCodeRecording(rec));
            }
            std::string why;
            solution = vision::solveGrayCode(camera, code.width, code.height, board, views, {}, &why);
            if (!solution)
                error = why;
            else
                error = heldOutRefusal("board corners", solution->heldOutMeanPx, maxError);
            if (error.empty()) drivers::savePairKeys(path, solution->pair);
        } catch (const std::exception& e) {
            error = e.what();
        }
        return [this, solution, error, path, client, recordLabel] {
            live_.reset();
            if (!error.empty()) {
                liveFailed(client, "projector", event("failed"), error);
                return;
            }
            liveAdopt(solution->pair);
            nlohmann::json figures = grayCodeSolutionJson(*solution);
            figures["file"] = path;
            if (!recordLabel.empty()) figures["recorded"] = recordLabel;
            char line[220];
            std::snprintf(line, sizeof line,
                          "calibrate projector: Gray code, %d poses, %d board corners; held-out back-projection %.3f "
                          "px mean, %.3f px max; stored in ",
                          solution->views, solution->points, solution->heldOutMeanPx, solution->heldOutMaxPx);
            liveStored(client, event("stored"), std::move(figures), line + path);
        };
    };
    if (!worker_->post(std::move(job), /*reserved=*/true)) liveWorkerFull(client, "projector");
}

}  // namespace keystone::daemon
