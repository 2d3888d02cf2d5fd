// Whether the calibration still fits what the tracker sees, in `status`,
// and `calibrate refine`: R and t re-estimated from the tracked frames
// (vision/planar/calibration_drift.hpp), written into calibration.yml on
// the worker (atomically, every other key as it was; the old file stays on
// a failure), and tracking resumed with them.
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "daemon/daemon.hpp"
#include "drivers/calibration_store.hpp"
#include "drivers/files.hpp"
#include "vision/calibration.hpp"
#include "vision/calibration_update.hpp"

namespace keystone::daemon {

namespace {

void logLine(const std::string& line) { std::fprintf(stderr, "keystoned: %s\n", line.c_str()); }

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

std::string describeShift(const Eigen::Vector3d& turnDeg, const Eigen::Vector3d& shiftMm) {
    char line[200];
    std::snprintf(line, sizeof line, "camera turned %.3f deg (%.3f %.3f %.3f), shifted %.2f mm (%.2f %.2f %.2f)",
                  turnDeg.norm(), turnDeg.x(), turnDeg.y(), turnDeg.z(), shiftMm.norm(), shiftMm.x(), shiftMm.y(),
                  shiftMm.z());
    return line;
}

bool samePair(const vision::ProCamPair& a, const vision::ProCamPair& b) {
    return (a.R - b.R).norm() == 0 && (a.t - b.t).norm() == 0 && (a.camera.K - b.camera.K).norm() == 0 &&
           (a.projector.K - b.projector.K).norm() == 0;
}

}  // namespace

void Daemon::driftStatus(nlohmann::json& j) const {
    if (!tracker_) return;
    const vision::DriftEstimate e = tracker_->drift().estimate();
    j["calibration"] = e.suspect ? "suspect" : "ok";
    j["calibration_check"] = {
        {"frames", e.frames},
        {"enough", e.enough},
        {"turn_deg", vec(e.turnDeg)},
        {"shift_mm", vec(e.shiftMm)},
        {"rotation_deg", e.rotationDeg},
        {"translation_mm", e.translationMm},
        {"turn_sigma_deg", e.turnSigmaDeg},
        {"shift_sigma_mm", e.shiftSigmaMm},
        {"chi2", e.chiSquare},
        {"residual_px", e.residualPx},
        {"poses_kept", tracker_->drift().posesKept()},
    };
}

void Daemon::checkDrift() {
    if (!tracker_) return;
    followUpRefine();
    const vision::DriftEstimate e = tracker_->drift().estimate();
    if (e.suspect == driftSuspect_) return;
    driftSuspect_ = e.suspect;
    const std::string shift = describeShift(e.turnDeg, e.shiftMm);
    char stat[80];
    std::snprintf(stat, sizeof stat, " over %d frames (chi2 %.0f)", e.frames, e.chiSquare);
    logLine(e.suspect ? "calibration suspect: " + shift + stat + "; keystonectl calibrate refine re-estimates R and t"
                      : "calibration fits the tracked frames again");
    server_->broadcast({{"event", "calibration"},
                        {"what", "check"},
                        {"stage", e.suspect ? "suspect" : "ok"},
                        {"turn_deg", vec(e.turnDeg)},
                        {"shift_mm", vec(e.shiftMm)},
                        {"frames", e.frames}});
}

std::optional<nlohmann::json> Daemon::calibrateRefine(const Request&, RequestContext& context) {
    if (!pair_ || !tracker_)
        return errorReply(errc::kFailed, "calibrate refine: there is no calibration to refine (" +
                                             (calibrationProblem_.empty() ? std::string("none loaded") : calibrationProblem_) +
                                             ")");
    if (live_) return errorReply(errc::kFailed, "calibrate refine: a " + live_->what + " calibration is running");
    if (refining_) return errorReply(errc::kFailed, "calibrate refine: a refinement is being stored; it ends shortly");
    // Refused at once when the kept poses cannot fix R and t (the same
    // check the worker's solve makes; a few milliseconds).
    std::string why;
    if (!vision::refineCalibration(tracker_->drift().samples(), tracker_->config().drift, &why))
        return errorReply(errc::kFailed, "calibrate refine: " + why + "; the calibration in use is kept");
    if (!startRefine(context.client))
        return errorReply(errc::kBusy, "calibrate refine: the daemon's worker is full; the calibration in use is kept");
    return std::nullopt;
}

void Daemon::followUpRefine() {
    // The edge points of the first refinement were located around planes
    // the stale pair predicted, which keeps part of the shift in them (a
    // tenth of a 0.3 degree turn on the simulated rig); once the tracker has
    // new poses under the refined pair, a second round takes the rest.
    if (!refineFollowUp_ || refining_ || live_ || !tracker_) return;
    const vision::DriftConfig& c = tracker_->config().drift;
    if (tracker_->drift().framesUsed() < c.minFrames || tracker_->drift().posesKept() < c.minRefineFrames) return;
    std::string why;
    if (!vision::refineCalibration(tracker_->drift().samples(), c, &why)) return;  // poses too alike yet: later
    refineFollowUp_ = false;
    startRefine(std::nullopt);
}

bool Daemon::startRefine(std::optional<uint64_t> client) {
    const vision::DriftSamples samples = tracker_->drift().samples();
    const vision::DriftConfig config = tracker_->config().drift;
    const std::string path = statePath(config_, config_.calibration);
    refining_ = true;
    auto job = [this, samples, config, path, client]() -> Worker::Completion {
        std::string error;
        std::optional<vision::DriftRefinement> refined;
        try {
            refined = vision::refineCalibration(samples, config, &error);
            if (refined) {
                // Only R and t change: the file's other keys (the camera's
                // and projector's, any a person added) are kept as written.
                std::error_code ec;
                const std::string text =
                    std::filesystem::exists(path, ec)
                        ? vision::replaceExtrinsics(drivers::readStateFile(path), path, refined->pair.R, refined->pair.t)
                        : vision::serializeCalibration(refined->pair);
                drivers::writeFileAtomic(path, text);
            }
        } catch (const std::exception& e) {
            error = e.what();
            refined.reset();
        }
        return [this, samples, refined, error, path, client] {
            refining_ = false;
            const auto fail = [&](const std::string& why) {
                logLine("calibrate refine: " + why + "; the calibration in use is kept");
                if (client) server_->reply(*client, errorReply(errc::kFailed, "calibrate refine: " + why +
                                                                                  "; the calibration in use is kept"));
            };
            if (!refined) return fail(error);
            // The pair changed while the worker wrote (a live calibration
            // stored another): that one stands.
            if (!pair_ || !samePair(*pair_, samples.pair)) return fail("the calibration changed meanwhile");
            pair_ = refined->pair;
            startTracker();
            prewarp_.reset();
            plane_.reset();
            driftSuspect_ = false;
            refineFollowUp_ = client.has_value();
            char line[160];
            std::snprintf(line, sizeof line, "calibrate refine%s: %d wall poses, residual %.3f -> %.3f px; ",
                          client ? "" : " (second round)", refined->frames, refined->residualBeforePx,
                          refined->residualAfterPx);
            logLine(line + describeShift(refined->turnDeg, refined->shiftMm) + "; stored in " + path);
            nlohmann::json figures = {
                {"refined", true},
                {"round", client ? 1 : 2},
                {"frames", refined->frames},
                {"points", refined->points},
                {"residual_before_px", refined->residualBeforePx},
                {"residual_after_px", refined->residualAfterPx},
                {"turn_deg", vec(refined->turnDeg)},
                {"shift_mm", vec(refined->shiftMm)},
                {"turn_sigma_deg", refined->turnSigmaDeg},
                {"shift_sigma_mm", refined->shiftSigmaMm},
                {"file", path},
            };
            nlohmann::json e = {{"event", "calibration"}, {"what", "refine"}, {"stage", "stored"}};
            e.update(figures);
            server_->broadcast(e);
            setState(paused_ ? State::Paused : surfaceActive() ? State::Surface : State::Searching);
            publishStatus();
            if (client) server_->reply(*client, okReply(std::move(figures)));
        };
    };
    if (!worker_->post(std::move(job), /*reserved=*/true)) {
        refining_ = false;
        return false;
    }
    return true;
}

}  // namespace keystone::daemon
