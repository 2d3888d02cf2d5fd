// The surface mode's commands (`mode`, `calibrate surface`), its part of
// `status` and of every output frame, and the stored map's loading. The
// photograph, the detection, the fit and the write run on the worker in two
// jobs, each completion on the loop saying how far it got to subscribers.
#include <filesystem>

#include "daemon/daemon.hpp"
#include "daemon/dir_files.hpp"
#include "drivers/calibration_store.hpp"

namespace keystone::daemon {

namespace {

void logLine(const std::string& line) { std::fprintf(stderr, "keystoned: %s\n", line.c_str()); }

const char* modeName(bool surface) { return surface ? "surface" : "planar"; }

nlohmann::json stageEvent(const std::string& stage) {
    return {{"event", "calibration"}, {"what", "surface"}, {"stage", stage}};
}

}  // namespace

void Daemon::loadSurfaceMap() {
    const std::string path = statePath(config_, config_.surfaceMap);
    surface_.map.reset();
    surface_.problem.clear();
    std::error_code ec;
    if (!std::filesystem::exists(path, ec) && !ec) {
        if (surface_.mode) surface_.problem = "no surface map " + path + "; run calibrate surface";
    } else {
        try {
            SurfaceMap m = parseSurfaceMap(drivers::readStateFile(path), path);
            if (m.content != cv::Size(config_.contentWidth, config_.contentHeight)) {
                // Not corrupt, made for other content: kept for a
                // configuration that matches it.
                surface_.problem = path + ": made for content " + std::to_string(m.content.width) + "x" +
                                   std::to_string(m.content.height) + ", the content is " +
                                   std::to_string(config_.contentWidth) + "x" + std::to_string(config_.contentHeight) +
                                   "; run calibrate surface again";
            } else {
                m.version = surface_.nextVersion++;
                surface_.map = std::move(m);
            }
        } catch (const drivers::UnreadableFile& e) {
            surface_.problem = std::string(e.what()) + "; kept";
        } catch (const std::exception& e) {
            surface_.problem = std::string("bad surface map: ") + e.what();
            try {
                surface_.problem += "; set aside as " + drivers::setAsideCorrupt(path);
            } catch (const std::exception& moved) {
                surface_.problem += std::string("; ") + moved.what();
            }
        }
    }
    if (!surface_.problem.empty()) logLine(surface_.problem);
    if (surface_.mode && !surface_.map) {
        surface_.mode = false;
        logLine("surface mode asked for without a usable map: running in planar mode");
    }
}

bool Daemon::surfaceFrame(ProjectorFrame& out) {
    if (surface_.pattern) {
        // The board fills the projector image as it is, nothing warped.
        const cv::Mat& image = surface_.pattern->image;
        if (image.data != shownContent_.data) {
            shownContent_ = image;
            ++contentVersion_;
        }
        out.content = image;
        out.contentVersion = contentVersion_;
        out.prewarp = Eigen::Matrix3d::Identity();
        out.projectorSize = image.size();
        out.greenFramePx = 0;
        return true;
    }
    if (!surface_.mode || !surface_.map) return false;
    out.map = surface_.map->map;
    out.mapVersion = surface_.map->version;
    out.greenFramePx = 0;
    return true;
}

void Daemon::showSurfacePattern() {
    ProjectorFrame out;
    out.content = content_->frame();
    surfaceFrame(out);
    display_->show(out);
}

void Daemon::surfaceStatus(nlohmann::json& j) const {
    j["mode"] = modeName(surface_.mode);
    if (surface_.map) j["surface"] = surfaceMapJson(*surface_.map);
    if (!surface_.problem.empty()) j["surface_error"] = surface_.problem;
    if (surface_.pattern) j["calibrating"] = "surface";
}

std::optional<nlohmann::json> Daemon::surfaceCommand(const Request& request, RequestContext& context) {
    if (request.command == Command::Calibrate) return calibrateSurface(request, context);
    const bool surface = request.mode == "surface";
    if (surface_.pattern) return errorReply(errc::kFailed, "a surface calibration is running; try again after it");
    if (surface && !surface_.map)
        return errorReply(errc::kFailed, "no surface map" + (surface_.problem.empty() ? std::string(": run calibrate surface")
                                                                                       : ": " + surface_.problem));
    if (surface != surface_.mode) {
        surface_.mode = surface;
        // Back in planar mode the tracker searches afresh: the wall may
        // have moved while it was not watching.
        if (!surface && tracker_) tracker_->reset();
        saveState();
        setState(paused_ ? State::Paused : surface ? State::Surface : State::Searching);
        server_->broadcast({{"event", "mode"}, {"mode", modeName(surface)}});
    }
    nlohmann::json reply = {{"mode", modeName(surface_.mode)}};
    if (surface_.map) reply["surface"] = surfaceMapJson(*surface_.map);
    return okReply(std::move(reply));
}

std::optional<nlohmann::json> Daemon::calibrateSurface(const Request& request, RequestContext& context) {
    if (surface_.pattern) return errorReply(errc::kFailed, "a surface calibration is already running");
    if (live_) return errorReply(errc::kFailed, "a " + live_->what + " calibration is running; try again after it");
    SurfaceCalibration c;
    if (request.passedFd) {
        const std::string problem = checkPassedFile(context.fd.get());
        if (!problem.empty()) return errorReply(errc::kPermissionDenied, problem);
        c.fd = std::make_shared<drivers::UniqueFd>(std::move(context.fd));
    } else if (!request.image.empty()) {
        if (!context.peer.privileged())
            return errorReply(errc::kPermissionDenied,
                              "a path alone is taken from root and the daemon's own user only; pass the photograph "
                              "as a descriptor (\"fd\": true; keystonectl does)");
        c.path = clientPath(request.image);
    } else if (!sim_) {
        return errorReply(errc::kFailed,
                          "calibrate surface needs the viewer camera's photograph of the projected board (\"image\"; "
                          "keystonectl calibrate surface --image FILE): only the simulated rig renders its own");
    }
    c.label = request.image.empty() ? std::string("the simulated viewer camera's capture")
                                    : (c.path.empty() ? request.image : c.path);
    // The board fills the projector image the output is calibrated for.
    cv::Size projector;
    if (pair_) projector = cv::Size(pair_->projector.width, pair_->projector.height);
    else if (surface_.map) projector = surface_.map->map->mapX.size();
    else projector = display_->snapshot().size();
    if (projector.empty())
        return errorReply(errc::kFailed, "the projector's size is not known yet (no calibration, nothing shown)");
    const cv::Size inner = request.innerCols > 0 ? cv::Size(request.innerCols, request.innerRows)
                                                 : cv::Size(config_.surfaceInnerCols, config_.surfaceInnerRows);
    try {
        c.pattern = std::make_shared<const vision::surface::CheckerboardPattern>(
            vision::surface::makeCheckerboardPattern(projector, inner));
    } catch (const std::exception& e) {
        return errorReply(errc::kFailed, e.what());
    }
    c.content = cv::Size(config_.contentWidth, config_.contentHeight);
    c.maxRmsPx = config_.surfaceMaxRmsPx;
    c.seed = config_.simSeed + framesProcessed_;
    c.mapPath = statePath(config_, config_.surfaceMap);
    const uint64_t client = context.client;

    auto detect = [this, c, client]() -> Worker::Completion {
        const SurfaceDetected d = captureAndDetect(c);
        return [this, c, d, client] {
            if (!d.error.empty()) {
                surfaceCalibrationFailed(client, d.error);
                return;
            }
            nlohmann::json event = stageEvent("detected");
            event["corners"] = d.corners.size();
            event["ms"] = d.ms;
            server_->broadcast(event);
            auto fit = [this, c, d, client]() -> Worker::Completion {
                const SurfaceStored s = fitAndStore(c, d);
                return [this, s, d, client] {
                    if (!s.error.empty()) {
                        surfaceCalibrationFailed(client, s.error);
                        return;
                    }
                    surface_.pattern.reset();
                    surface_.map = s.map;
                    surface_.map->version = surface_.nextVersion++;
                    surface_.problem.clear();
                    surface_.mode = true;
                    saveState();
                    setState(paused_ ? State::Paused : State::Surface);
                    nlohmann::json figures = s.figures;
                    figures["map"] = surface_.map->path;
                    figures["corners"] = d.corners.size();
                    figures["detect_ms"] = d.ms;
                    figures["fit_ms"] = s.ms;
                    nlohmann::json stored = stageEvent("stored");
                    stored.update(figures);
                    server_->broadcast(stored);
                    server_->broadcast({{"event", "mode"}, {"mode", "surface"}});
                    figures["mode"] = "surface";
                    server_->reply(client, okReply(std::move(figures)));
                };
            };
            // One calibration at a time: its second job may pass the bound.
            worker_->post(std::move(fit), /*reserved=*/true);
        };
    };
    surface_.pattern = c.pattern;
    if (!worker_->post(std::move(detect))) {
        surface_.pattern.reset();
        return errorReply(errc::kBusy, "the daemon's file worker is full; try again shortly");
    }
    setState(paused_ ? State::Paused : State::Surface);
    showSurfacePattern();
    nlohmann::json event = stageEvent("projecting");
    event["inner"] = {inner.width, inner.height};
    event["projector"] = {projector.width, projector.height};
    server_->broadcast(event);
    return std::nullopt;
}

void Daemon::surfaceCalibrationFailed(uint64_t client, const std::string& why) {
    surface_.pattern.reset();
    // The next frame shows what was shown before.
    if (!surface_.mode) setState(paused_ ? State::Paused : State::Searching);
    nlohmann::json event = stageEvent("failed");
    event["reason"] = why;
    server_->broadcast(event);
    logLine("calibrate surface: " + why);
    server_->reply(client, errorReply(errc::kFailed, "calibrate surface: " + why + (surface_.map ? "; the previous map is kept" : "")));
}

}  // namespace keystone::daemon
