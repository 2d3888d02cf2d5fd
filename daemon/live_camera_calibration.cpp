// `calibrate camera` (daemon/live_calibration.hpp): the daemon's own camera
// watches a person show a printed checkerboard (vision/camera_session.hpp),
// the projector dark; the views are solved on the worker with the code
// behind keystone-tool calibrate-camera, the camera's keys of
// calibration.yml written atomically (the projector's kept), and tracking
// resumes with the new intrinsics.
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>

#include "daemon/daemon.hpp"
#include "daemon/dir_files.hpp"
#include "drivers/camera_keys.hpp"

namespace keystone::daemon {

namespace {

void logLine(const std::string& line) { std::fprintf(stderr, "keystoned: %s\n", line.c_str()); }

nlohmann::json event(const std::string& stage) {
    return {{"event", "calibration"}, {"what", "camera"}, {"stage", stage}};
}

// A camera model to measure the board's turn with when none is known for
// these frames: a 64-degree horizontal field, the centre in the middle.
vision::CameraModel guessCamera(cv::Size size) {
    vision::CameraModel c;
    c.width = size.width;
    c.height = size.height;
    const double f = 0.8 * size.width;
    c.K << f, 0, 0.5 * (size.width - 1), 0, f, 0.5 * (size.height - 1), 0, 0, 1;
    return c;
}

std::string boardFrameName(size_t i) {
    char name[32];
    std::snprintf(name, sizeof name, "board-%02zu.png", i + 1);
    return name;
}

}  // namespace

std::optional<nlohmann::json> Daemon::startLiveCamera(const Request& request, RequestContext&,
                                                      std::unique_ptr<LiveCalibration> live) {
    const cv::Size size = lastCamera_.size();
    const vision::CameraModel* known = pair_ ? &pair_->camera : cameraOnly_ ? &*cameraOnly_ : nullptr;
    const vision::CameraModel guess =
        known && known->width == size.width && known->height == size.height ? *known : guessCamera(size);
    vision::CameraSessionOptions o;
    o.keepFrames = live->recordDir != nullptr;
    const cv::Size inner(request.innerCols, request.innerRows);
    try {
        live->camera = std::make_unique<vision::CameraSession>(guess, inner, request.squareMetres, o);
    } catch (const std::exception& e) {
        return errorReply(errc::kBadRequest, std::string("calibrate camera: ") + e.what());
    }
    live_ = std::move(live);
    // As for the projector: the simulated person starts the board's poses now.
    if (sim_) sim_->restartScript();
    nlohmann::json e = event("started");
    e["inner"] = {inner.width, inner.height};
    e["square"] = request.squareMetres;
    e["message"] = live_->camera->guidance();
    e["missing"] = live_->camera->missing();
    server_->broadcast(e);
    char line[128];
    std::snprintf(line, sizeof line, "calibrate camera: started, %dx%d inner corners, squares of %g m", inner.width,
                  inner.height, request.squareMetres);
    logLine(line);
    return std::nullopt;
}

void Daemon::liveCameraFrame(const drivers::Frame& frame) {
    if (frame.image.type() != CV_8UC3) return;
    ++live_->frames;
    const vision::CameraSessionStep step = live_->camera->onFrame(frame.image);
    if (step.event == vision::CameraSessionEvent::None) return;
    static const char* const kStages[] = {"none", "guidance", "pose_taken", "complete"};
    nlohmann::json e = event(kStages[static_cast<int>(step.event)]);
    e["message"] = step.message;
    e["poses"] = live_->camera->viewCount();
    e["missing"] = live_->camera->missing();
    server_->broadcast(e);
    if (step.event == vision::CameraSessionEvent::Complete) solveLiveCamera();
}

void Daemon::solveLiveCamera() {
    live_->solving = true;
    server_->broadcast(event("solving"));
    const vision::CameraSession& session = *live_->camera;
    const std::vector<vision::CalibrationView> views = session.views();
    const std::vector<cv::Mat> frames = session.frames();
    const cv::Size size = session.imageSize(), inner = session.inner();
    const double square = session.squareMetres();
    const std::shared_ptr<drivers::UniqueFd> recordDir = live_->recordDir;
    const std::string recordLabel = live_->recordLabel;
    const double maxError = config_.calibrationMaxErrorPx;
    const std::string path = statePath(config_, config_.calibration);
    const uint64_t client = live_->client;
    auto job = [this, views, frames, size, inner, square, recordDir, recordLabel, maxError, path,
                client]() -> Worker::Completion {
        std::string error;
        std::optional<vision::CameraCalibrationResult> result;
        try {
            if (recordDir) {
                // The views first, as keystone-tool calibrate-camera takes
                // them: a failed solve is worth a look offline.
                for (size_t i = 0; i < frames.size(); ++i) {
                    std::vector<uchar> png;
                    if (!cv::imencode(".png", frames[i], png))
                        throw std::runtime_error("Failed to encode a frame for " + recordLabel);
                    writeAtAtomic(recordDir->get(), boardFrameName(i),
                                  std::string_view(reinterpret_cast<const char*>(png.data()), png.size()), recordLabel,
                                  false);
                }
                syncDirectory(recordDir->get(), recordLabel);
            }
            result = vision::calibrateCameraFromViews(views, size, inner, square);
            if (!(result->rmsPx <= maxError)) {
                char line[160];
                std::snprintf(line, sizeof line,
                              "the board's corners reproject %.3f px RMS, above calibration.max_error_px %.3f",
                              result->rmsPx, maxError);
                error = line;
            } else {
                drivers::saveCameraKeys(path, result->camera);
            }
        } catch (const std::exception& e) {
            error = e.what();
        }
        return [this, result, error, path, client, recordLabel] {
            live_.reset();
            if (!error.empty()) {
                liveFailed(client, "camera", event("failed"), error);
                return;
            }
            const vision::CameraModel& camera = result->camera;
            if (pair_) {
                // The projector's keys stay; they were solved with the old
                // intrinsics, so a calibrate projector is worth doing next.
                pair_->camera = camera;
                startTracker();
            } else {
                cameraOnly_ = camera;
                calibrationProblem_ = path + ": the camera's keys only; run keystonectl calibrate projector --card WxH";
            }
            calibrationUnreadable_ = false;
            prewarp_.reset();
            plane_.reset();
            nlohmann::json figures = {
                {"poses", static_cast<int>(result->views.size() - result->rejected.size())},
                {"rms_px", result->rmsPx},
                {"camera_matrix", {camera.K(0, 0), camera.K(0, 1), camera.K(0, 2), camera.K(1, 0), camera.K(1, 1),
                                   camera.K(1, 2), camera.K(2, 0), camera.K(2, 1), camera.K(2, 2)}},
                {"camera_distortion", {camera.distortion.k1, camera.distortion.k2, camera.distortion.p1,
                                       camera.distortion.p2, camera.distortion.k3}},
                {"rejected", result->rejected},
                {"file", path},
            };
            nlohmann::json perView = nlohmann::json::array();
            for (const auto& v : result->views) perView.push_back({{"name", v.name}, {"rms_px", v.rmsPx}, {"used", v.used}});
            figures["views"] = perView;
            if (!recordLabel.empty()) figures["recorded"] = recordLabel;
            if (pair_) figures["projector_kept"] = true;
            char line[200];
            std::snprintf(line, sizeof line,
                          "calibrate camera: %d views, RMS %.3f px, fx %.2f fy %.2f cx %.2f cy %.2f; camera keys "
                          "stored in ",
                          figures["poses"].get<int>(), result->rmsPx, camera.K(0, 0), camera.K(1, 1), camera.K(0, 2),
                          camera.K(1, 2));
            liveStored(client, event("stored"), std::move(figures), line + path);
        };
    };
    if (!worker_->post(std::move(job), /*reserved=*/true)) liveWorkerFull(client, "camera");
}

}  // namespace keystone::daemon
