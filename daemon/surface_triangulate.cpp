// The triangulated surface calibration (`calibrate surface --triangulate`):
// no camera where the audience is, only the board's own calibrated pair.
// The daemon shows the checkerboard, lets [calibration] settle_frames
// camera frames pass, and hands the next frame of its own camera to the
// worker: the board is found there, each corner is triangulated from the
// camera's and the projector's rays (vision/surface/virtual_viewer.hpp), a
// virtual viewer is placed on the surface's axis at the viewer distance,
// and the corners as it sees them go to the same fit and store as a viewer
// camera's photograph (daemon/surface_commands.cpp). A frame where the
// board is not found is retried on later frames, a few times; no frame
// within kTimeoutSeconds fails the calibration. Either failure keeps the
// previous map.
#include <chrono>
#include <cstdio>

#include "daemon/daemon.hpp"
#include "vision/surface/virtual_viewer.hpp"

namespace keystone::daemon {

namespace {

// Waits for the camera (a lost camera comes back within a few seconds of
// back-off) and, under emulation, for slow detections.
constexpr double kTimeoutSeconds = 30;

std::string innerText(cv::Size inner) { return std::to_string(inner.width) + "x" + std::to_string(inner.height); }

}  // namespace

SurfaceDetected triangulateBoard(const SurfaceCalibration& c, const cv::Mat& frame) {
    namespace vs = vision::surface;
    const auto t0 = std::chrono::steady_clock::now();
    SurfaceDetected d;
    const vs::CheckerboardDetection found = vs::detectCheckerboard(frame, c.pattern->inner);
    if (!found.found) {
        d.error = "the board camera's frame: checkerboard of " + innerText(c.pattern->inner) +
                  " inner corners not found: " + found.reason;
        return d;
    }
    const vs::Triangulation t = vs::triangulateCorners(*c.pair, found.corners, c.pattern->corners);
    if (!t.error.empty()) {
        d.error = t.error + " (does calibration.yml describe this board?)";
        return d;
    }
    const double gapMm = 1000 * t.rmsGapM;
    if (gapMm > kMaxRayGapMm) {
        char gap[32];
        std::snprintf(gap, sizeof gap, "%.1f", gapMm);
        d.error = std::string("the camera's and the projector's rays pass ") + gap +
                  " mm apart RMS at the corners: calibration.yml no longer describes this board's pair "
                  "(calibrate projector again)";
        return d;
    }
    try {
        const vs::VirtualViewer viewer = vs::viewerOnAxis(t.points, c.viewerDistanceM, kVirtualViewerSize);
        d.corners = vs::viewedCorners(viewer, t.points);
        SurfaceViewer v;
        v.K = viewer.camera.K;
        v.R = viewer.R;
        v.centre = viewer.centre;
        v.distanceM = c.viewerDistanceM;
        v.rmsGapMm = gapMm;
        v.boardCorners = found.corners.size();
        d.viewer = v;
    } catch (const std::exception& e) {
        d.error = e.what();
        return d;
    }
    d.camera = kVirtualViewerSize;
    d.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return d;
}

void Daemon::surfaceBoardCapture(SurfaceCalibration c, uint64_t client) {
    surface_.lit = 0;
    showSurfacePattern();
    nlohmann::json event = {{"event", "calibration"}, {"what", "surface"}, {"stage", "projecting"}};
    event["inner"] = {c.pattern->inner.width, c.pattern->inner.height};
    event["projector"] = {c.pattern->image.cols, c.pattern->image.rows};
    event["view"] = "triangulated";
    server_->broadcast(event);
    auto b = std::make_shared<BoardCapture>();
    b->calibration = std::move(c);
    b->client = client;
    b->settle = config_.calibrationSettleFrames;
    surface_.board = b;
    const uint64_t at = loop_.now() + static_cast<uint64_t>(kTimeoutSeconds * 1e6);
    if (surface_.boardTimer) {
        surface_.boardTimer.setTime(at);
        surface_.boardTimer.oneshot();
    } else {
        surface_.boardTimer = loop_.addTimer(at, [this](uint64_t) {
            const std::shared_ptr<BoardCapture> timedOut = std::move(surface_.board);
            if (!timedOut) return;
            surfaceCalibrationFailed(timedOut->client,
                                     "no frame of the board camera showed the board within " +
                                         std::to_string(static_cast<int>(kTimeoutSeconds)) + " s" +
                                         (timedOut->lastError.empty() ? "" : " (" + timedOut->lastError + ")"));
        });
    }
}

void Daemon::surfaceBoardFrame(const drivers::Frame& frame) {
    const std::shared_ptr<BoardCapture> b = surface_.board;
    if (!b || b->detecting) return;
    if (b->settle > 0) {
        // Frames taken before the board reached the camera.
        --b->settle;
        return;
    }
    const vision::CameraModel& cam = b->calibration.pair->camera;
    if (frame.image.cols != cam.width || frame.image.rows != cam.height || frame.image.type() != CV_8UC3) {
        surface_.board.reset();
        surface_.boardTimer.disable();
        surfaceCalibrationFailed(b->client, "camera frames are " + std::to_string(frame.image.cols) + "x" +
                                                std::to_string(frame.image.rows) + ", the calibration is for " +
                                                std::to_string(cam.width) + "x" + std::to_string(cam.height));
        return;
    }
    b->detecting = true;
    auto job = [this, b, c = b->calibration, image = frame.image.clone()]() -> Worker::Completion {
        SurfaceDetected d = triangulateBoard(c, image);
        return [this, b, d = std::move(d)]() mutable {
            if (surface_.board != b) return;  // given up meanwhile
            if (!d.error.empty() && --b->tries > 0) {
                // A frame the board was not found in (the camera still
                // adjusting, someone walking by): a later one.
                b->lastError = d.error;
                b->detecting = false;
                b->settle = config_.calibrationSettleFrames;
                return;
            }
            surface_.board.reset();
            surface_.boardTimer.disable();
            surfaceDetected(b->calibration, {}, std::move(d), b->client);
        };
    };
    worker_->post(std::move(job), /*reserved=*/true);
}

}  // namespace keystone::daemon
