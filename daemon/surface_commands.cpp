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

std::optional<SurfaceMap> Daemon::loadOneSurfaceMap(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec) && !ec) {
        if (surface_.mode) surface_.problem = "no surface map " + path + "; run calibrate surface";
        return std::nullopt;
    }
    try {
        SurfaceMap m = parseSurfaceMap(drivers::readStateFile(path), path);
        if (m.content != cv::Size(config_.contentWidth, config_.contentHeight)) {
            // Not corrupt, made for other content: kept for a
            // configuration that matches it.
            surface_.problem = path + ": made for content " + std::to_string(m.content.width) + "x" +
                               std::to_string(m.content.height) + ", the content is " +
                               std::to_string(config_.contentWidth) + "x" + std::to_string(config_.contentHeight) +
                               "; run calibrate surface again";
            return std::nullopt;
        }
        m.version = surface_.nextVersion++;
        return m;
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
    return std::nullopt;
}

void Daemon::loadSurfaceMap() {
    const std::string path = statePath(config_, config_.surfaceMap);
    surface_.map.reset();
    surface_.secondMap.reset();
    surface_.problem.clear();
    surface_.map = loadOneSurfaceMap(path);
    if (config_.surfaceProjectors == 2 && surface_.map) {
        surface_.secondMap = loadOneSurfaceMap(secondMapPath(path));
        if (surface_.secondMap && surface_.secondMap->targetRect != surface_.map->targetRect) {
            // Each projector's map places the content in the same rectangle:
            // two that do not are from different calibrations.
            surface_.problem = path + " and " + surface_.secondMap->path +
                               " are from different calibrations (their target rectangles differ); run calibrate surface";
            surface_.secondMap.reset();
        }
        if (!surface_.secondMap) {
            if (surface_.problem.empty())
                surface_.problem = "no map for the second projector (" + secondMapPath(path) + "); run calibrate surface";
            surface_.map.reset();
        }
    }
    if (!surface_.problem.empty()) logLine(surface_.problem);
    if (surface_.mode && !surface_.map) {
        surface_.mode = false;
        logLine("surface mode asked for without a usable map: running in planar mode");
    }
    cv::Size projector = pair_ ? cv::Size(pair_->projector.width, pair_->projector.height) : cv::Size();
    if (projector.empty() && surface_.map) projector = surface_.map->map->mapX.size();
    openSecondOutput(projector);
}

void Daemon::openSecondOutput(cv::Size projector) {
    if (config_.surfaceProjectors < 2 || surface_.second || projector.empty()) return;
    if (config_.display == DisplayKind::Kms) {
        Config second = config_;
        second.displayConnector = config_.surfaceSecondConnector;
        surface_.second = makeDisplay(second, loop_, nullptr, projector);
    } else {
        // The simulated rig and headless set-ups: drawn offscreen, seen
        // through snapshots (and the simulated viewer camera).
        surface_.second = std::make_unique<HeadlessDisplay>(makeOffscreenRenderer(config_.renderer), projector);
    }
    surface_.dark = cv::Mat::zeros(projector, CV_8UC3);
    logLine("second projector's output: " + surface_.second->describe());
}

void Daemon::showSecondOutput(const cv::Mat& content, uint64_t contentVersion,
                              const std::shared_ptr<const drivers::CapturedBuffer>& buffer) {
    if (!surface_.second) return;
    ProjectorFrame f;
    const bool mapped = !surface_.pattern && surface_.mode && surface_.secondMap;
    if (mapped) {
        f.content = content;
        f.buffer = buffer;
        f.map = surface_.secondMap->map;
        f.mapVersion = surface_.secondMap->version;
    } else {
        // The board while it is this projector's turn, black otherwise
        // (planar mode corrects the first projector only).
        f.content = surface_.pattern && surface_.lit == 1 ? surface_.pattern->image : surface_.dark;
        f.prewarp = Eigen::Matrix3d::Identity();
        f.projectorSize = f.content.size();
    }
    if (mapped) {
        f.contentVersion = contentVersion;
    } else {
        if (f.content.data != surface_.secondShown.data) ++surface_.secondContentVersion;
        f.contentVersion = surface_.secondContentVersion | (uint64_t{1} << 63);
    }
    const uint64_t mapVersion = mapped ? f.mapVersion : 0;
    // Drawn when what it shows changed: the second output has no tracker
    // to feed.
    if (f.content.data == surface_.secondShown.data && f.buffer == surface_.secondBuffer &&
        mapVersion == surface_.secondShownMap)
        return;
    surface_.secondShown = f.content;
    surface_.secondBuffer = f.buffer;
    surface_.secondShownMap = mapVersion;
    f.greenFramePx = 0;
    surface_.second->show(f);
}

void Daemon::showUnwarped(const cv::Mat& image, ProjectorFrame& out) {
    if (image.data != shownContent_.data || shownBuffer_) {
        shownContent_ = image;
        shownBuffer_.reset();
        ++contentVersion_;
    }
    out.content = image;
    out.buffer.reset();
    out.contentVersion = contentVersion_;
    out.prewarp = Eigen::Matrix3d::Identity();
    out.projectorSize = image.size();
    out.greenFramePx = 0;
}

bool Daemon::surfaceFrame(ProjectorFrame& out) {
    showSecondOutput(out.content, out.contentVersion, out.buffer);
    if (surface_.pattern) {
        // The board fills the projector image as it is, nothing warped (or
        // black while the second projector shows it).
        showUnwarped(surface_.lit == 0 ? surface_.pattern->image : surface_.dark, out);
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
    out.buffer = content_->buffer();
    surfaceFrame(out);
    display_->show(out);
}

void Daemon::surfaceStatus(nlohmann::json& j) const {
    j["mode"] = modeName(surface_.mode);
    if (surface_.map) j["surface"] = surfaceMapJson(*surface_.map);
    if (surface_.map && surface_.secondMap) j["surface"]["second"] = surfaceMapJson(*surface_.secondMap);
    if (config_.surfaceProjectors > 1) j["projectors"] = config_.surfaceProjectors;
    if (!surface_.problem.empty()) j["surface_error"] = surface_.problem;
    if (surface_.pattern) {
        j["calibrating"] = "surface";
        if (config_.surfaceProjectors > 1) j["calibrating_projector"] = surface_.lit;
    }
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
    if (surface_.map && surface_.secondMap) reply["surface"]["second"] = surfaceMapJson(*surface_.secondMap);
    return okReply(std::move(reply));
}

std::optional<nlohmann::json> Daemon::calibrateSurface(const Request& request, RequestContext& context) {
    if (surface_.pattern) return errorReply(errc::kFailed, "a surface calibration is already running");
    if (live_) return errorReply(errc::kFailed, "a " + live_->what + " calibration is running; try again after it");
    SurfaceCalibration c;
    if (request.triangulate) {
        // The board's own pair: its camera sees the board, calibration.yml
        // places its rays.
        if (!pair_)
            return errorReply(errc::kFailed, "calibrate surface --triangulate needs the calibrated camera and projector "
                                             "(calibration.yml with the projector's keys: calibrate projector)" +
                                                 (calibrationProblem_.empty() ? "" : "; " + calibrationProblem_));
        if (!source_) return errorReply(errc::kFailed, "calibrate surface --triangulate needs the camera: " + sourceProblem_);
        if (config_.surfaceProjectors > 1)
            return errorReply(errc::kFailed, "calibrate surface --triangulate calibrates the board's own projector: "
                                             "with two projectors a viewer camera (--camera DEVICE) sees both");
        c.triangulate = true;
        c.pair = std::make_shared<const vision::ProCamPair>(*pair_);
        c.viewerDistanceM = request.viewerDistanceM > 0 ? request.viewerDistanceM : config_.surfaceViewerDistanceM;
    } else if (!request.camera.empty()) {
        // The daemon opens it with its own rights: a V4L2 capture node or a
        // libcamera id, never another path.
        const std::string& cam = request.camera;
        const bool node = cam.rfind("/dev/video", 0) == 0 || cam.rfind("/dev/v4l/", 0) == 0;
        if (cam.find("..") != std::string::npos || (cam[0] == '/' && !node))
            return errorReply(errc::kBadRequest, "'camera' must be a V4L2 node (/dev/videoN, /dev/v4l/...) or a "
                                                 "libcamera camera id, not " + cam);
        c.camera = cam;
    } else if (request.passedFd) {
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
    c.label = c.triangulate              ? std::string("the board camera")
              : !c.camera.empty()        ? "viewer camera " + c.camera
              : request.image.empty() ? std::string("the simulated viewer camera's capture")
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
    c.extend = config_.surfaceExtend;
    c.seed = config_.simSeed + framesProcessed_;
    c.mapPath = statePath(config_, config_.surfaceMap);
    c.projectors = config_.surfaceProjectors;
    if (c.projectors > 1 && (c.fd || !c.path.empty()))
        return errorReply(errc::kFailed,
                          "two projectors are calibrated from one capture each, the board on one projector at a "
                          "time: a single photograph cannot be taken for both (--camera DEVICE captures each; "
                          "the simulated rig renders its own)");
    openSecondOutput(projector);
    if (c.projectors > 1 && !surface_.second)
        return errorReply(errc::kFailed, "the second projector's output could not be opened");
    if (surface_.dark.size() != projector) surface_.dark = cv::Mat::zeros(projector, CV_8UC3);
    if (worker_->pending() >= worker_->capacity())
        return errorReply(errc::kBusy, "the daemon's file worker is full; try again shortly");
    surface_.pattern = c.pattern;
    surface_.lit = 0;
    ++surface_.calibration;
    surface_.client = context.client;
    surface_.storing = false;
    if (c.triangulate) surfaceBoardCapture(std::move(c), context.client);
    else surfaceCapture(std::move(c), {}, context.client);
    setState(paused_ ? State::Paused : State::Surface);
    return std::nullopt;
}

void Daemon::surfaceCapture(SurfaceCalibration c, std::vector<SurfaceDetected> done, uint64_t client) {
    c.lit = static_cast<int>(done.size());
    surface_.lit = c.lit;
    showSurfacePattern();
    nlohmann::json event = stageEvent("projecting");
    event["inner"] = {c.pattern->inner.width, c.pattern->inner.height};
    event["projector"] = {c.pattern->image.cols, c.pattern->image.rows};
    if (c.projectors > 1) event["output"] = c.lit;
    server_->broadcast(event);

    auto detect = [this, c, done, client, id = surface_.calibration]() -> Worker::Completion {
        SurfaceDetected d = captureAndDetect(c);
        return [this, c, done, d, client, id]() mutable {
            if (id != surface_.calibration || !surface_.pattern) return;  // aborted meanwhile
            surfaceDetected(std::move(c), std::move(done), std::move(d), client);
        };
    };
    // The first job was checked for room by the command; the later ones
    // belong to a calibration already under way.
    worker_->post(std::move(detect), /*reserved=*/true);
}

void Daemon::surfaceDetected(SurfaceCalibration c, std::vector<SurfaceDetected> done, SurfaceDetected d, uint64_t client) {
    if (!d.error.empty()) {
        surfaceCalibrationFailed(client, (c.projectors > 1 ? "projector " + std::to_string(c.lit) + ": " : "") + d.error);
        return;
    }
    nlohmann::json detected = stageEvent("detected");
    detected["corners"] = d.corners.size();
    detected["ms"] = d.ms;
    if (c.projectors > 1) detected["output"] = c.lit;
    if (d.viewer) {
        detected["rms_gap_mm"] = d.viewer->rmsGapMm;
        detected["viewer_centre"] = {d.viewer->centre.x(), d.viewer->centre.y(), d.viewer->centre.z()};
    }
    server_->broadcast(detected);
    done.push_back(std::move(d));
    if (static_cast<int>(done.size()) < c.projectors) {
        surfaceCapture(std::move(c), std::move(done), client);
        return;
    }
    surface_.storing = true;
    auto fit = [this, c, done, client]() -> Worker::Completion {
        const SurfaceStored s = fitAndStore(c, done);
        return [this, s, done, client] {
            surface_.storing = false;
            if (!s.error.empty()) {
                surfaceCalibrationFailed(client, s.error);
                return;
            }
            surface_.pattern.reset();
            surface_.map = s.map;
            surface_.map->version = surface_.nextVersion++;
            surface_.secondMap = s.secondMap;
            if (surface_.secondMap) surface_.secondMap->version = surface_.nextVersion++;
            surface_.problem.clear();
            surface_.mode = true;
            saveState();
            setState(paused_ ? State::Paused : State::Surface);
            nlohmann::json figures = s.figures;
            figures["map"] = surface_.map->path;
            figures["corners"] = done.front().corners.size();
            double detectMs = 0;
            for (const auto& each : done) detectMs += each.ms;
            figures["detect_ms"] = detectMs;
            figures["fit_ms"] = s.ms;
            nlohmann::json stored = stageEvent("stored");
            stored.update(figures);
            server_->broadcast(stored);
            server_->broadcast({{"event", "mode"}, {"mode", "surface"}});
            figures["mode"] = "surface";
            server_->reply(client, okReply(std::move(figures)));
        };
    };
    // One calibration at a time: its later jobs may pass the bound.
    worker_->post(std::move(fit), /*reserved=*/true);
}

nlohmann::json Daemon::abortSurfaceCalibration() {
    if (surface_.storing)
        return errorReply(errc::kFailed, "the surface calibration's map is being fitted and stored; it ends shortly");
    const uint64_t waiting = surface_.client;
    // Whatever its jobs on the worker still bring back is dropped (the
    // capture and the detection store nothing), and a triangulated one no
    // longer waits for the board camera.
    ++surface_.calibration;
    surface_.board.reset();
    if (surface_.boardTimer) surface_.boardTimer.disable();
    surface_.pattern.reset();
    surface_.lit = 0;
    if (!surface_.mode) setState(paused_ ? State::Paused : State::Searching);
    logLine("calibrate surface: aborted");
    server_->broadcast(stageEvent("aborted"));
    server_->reply(waiting, errorReply(errc::kFailed, std::string("calibrate surface: aborted; ") +
                                                          (surface_.map ? "the previous map is kept" : "no map stored")));
    return okReply({{"aborted", "surface"}});
}

void Daemon::surfaceCalibrationFailed(uint64_t client, const std::string& why) {
    surface_.pattern.reset();
    surface_.lit = 0;
    // The next frame shows what was shown before.
    if (!surface_.mode) setState(paused_ ? State::Paused : State::Searching);
    nlohmann::json event = stageEvent("failed");
    event["reason"] = why;
    server_->broadcast(event);
    logLine("calibrate surface: " + why);
    server_->reply(client, errorReply(errc::kFailed, "calibrate surface: " + why + (surface_.map ? "; the previous map is kept" : "")));
}

}  // namespace keystone::daemon
