// keystone-tool compare-procam [--camera WxH] [--poses N] [--noise SIGMA]
// [--seed S] [--board COLSxROWS --square M] [--tremor] [--record DIR] [--json]: the projector-camera calibration's two
// methods on the same simulated poses (sim/procam_board_session.hpp): seed
// 000's crosses on a plain card and the Gray code over a printed board,
// the same rig, placements, noise and blur, each solved as the daemon and
// calibrate-procam solve it, and each result against the rig's truth.
// --tremor: the target held by hand through each pose's sequence (the
// session's tremor, each pattern shown for 0.1 s) instead of at rest.
// --record writes both sessions as calibrate-procam reads them
// (DIR/crosses, DIR/graycode).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivers/files.hpp"
#include "sim/procam_board_session.hpp"
#include "tools/keystone-tool/commands.hpp"
#include "vision/graycode_captures.hpp"
#include "vision/procam_captures.hpp"

namespace keystone::tool {

namespace {

struct MethodRun {
    std::string method;
    int poses = 0;           // poses solved
    int framesPerPose = 0;
    int points = 0;
    double heldOutMeanPx = 0, heldOutMaxPx = 0;
    sim::PairError truth;
    double renderSeconds = 0, detectSeconds = 0, solveMs = 0;
    std::string error;
};

double since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void recordFrames(const std::string& dir, int pose, const std::vector<cv::Mat>& frames) {
    for (size_t f = 0; f < frames.size(); ++f) {
        const std::string path = dir + "/" + vision::procamFrameName(pose, static_cast<int>(f));
        if (!cv::imwrite(path, frames[f])) throw std::runtime_error(path + ": cannot write");
    }
}

}  // namespace

int runCompareProcam(int argc, char** argv) {
    int width = 640, height = 480, poses = 12;
    double noise = 2.0;
    uint64_t seed = 1;
    std::string record;
    bool json = false;
    sim::ProCamBoardSession session;
    sim::PoseHolding holding;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        const auto value = [&]() -> std::string {
            if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
            return argv[++i];
        };
        if (a == "--camera") {
            const std::string v = value();
            if (std::sscanf(v.c_str(), "%dx%d", &width, &height) != 2 || width < 64 || height < 48)
                throw std::invalid_argument("--camera must be WxH, at least 64x48, not '" + v + "'");
        } else if (a == "--poses") {
            poses = std::stoi(value());
        } else if (a == "--noise") {
            noise = std::stod(value());
            if (!(noise >= 0)) throw std::invalid_argument("--noise must be >= 0");
        } else if (a == "--seed") {
            seed = std::stoull(value());
        } else if (a == "--board") {
            const std::string v = value();
            if (std::sscanf(v.c_str(), "%dx%d", &session.board.inner.width, &session.board.inner.height) != 2 ||
                session.board.inner.width < 3 || session.board.inner.height < 3)
                throw std::invalid_argument("--board must be COLSxROWS, at least 3x3, not '" + v + "'");
        } else if (a == "--square") {
            session.board.squareMetres = std::stod(value());
            if (!(session.board.squareMetres > 0.005 && session.board.squareMetres < 0.5))
                throw std::invalid_argument("--square must be 0.005 .. 0.5 metres");
        } else if (a == "--tremor") {
            holding.tremor = true;
        } else if (a == "--record") {
            record = value();
        } else if (a == "--json") {
            json = true;
        } else {
            throw std::invalid_argument("unknown argument '" + a + "'");
        }
    }
    if (poses < 3 || poses > static_cast<int>(session.card.placements.size()))
        throw std::invalid_argument("--poses must be 3 .. " + std::to_string(session.card.placements.size()));
    const sim::Rig rig = sim::procamSessionRig(width, height, noise, seed);
    const vision::ProCamPair& truth = rig.pair();
    const std::string crossesDir = record.empty() ? "" : record + "/crosses";
    const std::string grayDir = record.empty() ? "" : record + "/graycode";
    if (!record.empty()) {
        std::filesystem::create_directories(crossesDir);
        std::filesystem::create_directories(grayDir);
    }

    std::vector<MethodRun> runs;
    {  // Seed 000's crosses on the plain card, with the closing white frame.
        MethodRun r;
        r.method = "crosses";
        const vision::CrossGrid grid;
        std::vector<cv::Mat> patterns = vision::calibrationPatterns(grid);
        patterns.push_back(patterns.front());
        r.framesPerPose = static_cast<int>(patterns.size());
        std::vector<vision::ProCamView> views;
        for (int p = 0; p < poses; ++p) {
            auto t0 = std::chrono::steady_clock::now();
            const auto frames = sim::renderStillPose(rig, session, sim::HeldTarget::PlainCard, static_cast<size_t>(p),
                                                     patterns, seed, holding);
            r.renderSeconds += since(t0);
            if (!crossesDir.empty()) recordFrames(crossesDir, p, frames);
            t0 = std::chrono::steady_clock::now();
            if (auto v = vision::recordedView(frames, truth.camera, grid)) views.push_back(*v);
            r.detectSeconds += since(t0);
        }
        if (!crossesDir.empty())
            drivers::writeFileAtomic(crossesDir + "/procam.yml",
                                     vision::serializeProCamRecording({truth.camera, grid, session.card.cardSize, poses}));
        std::string why;
        const auto t0 = std::chrono::steady_clock::now();
        const auto s = vision::solveProCam(truth.camera, grid, session.card.cardSize, views, {}, &why);
        r.solveMs = 1e3 * since(t0);
        if (s) {
            r.poses = s->views;
            r.points = s->points;
            r.heldOutMeanPx = s->heldOutMeanPx;
            r.heldOutMaxPx = s->heldOutMaxPx;
            r.truth = sim::pairError(truth, s->pair);
        } else {
            r.error = why;
        }
        runs.push_back(r);
    }
    {  // The Gray code over the printed board.
        MethodRun r;
        r.method = "graycode";
        vision::GrayCodeOptions code;
        code.width = truth.projector.width;
        code.height = truth.projector.height;
        const auto patterns = vision::grayCodePatterns(code);
        r.framesPerPose = static_cast<int>(patterns.size());
        std::vector<vision::GrayCodeView> views;
        for (int p = 0; p < poses; ++p) {
            auto t0 = std::chrono::steady_clock::now();
            const auto frames = sim::renderStillPose(rig, session, sim::HeldTarget::PrintedBoard,
                                                     static_cast<size_t>(p), patterns, seed, holding);
            r.renderSeconds += since(t0);
            if (!grayDir.empty()) recordFrames(grayDir, p, frames);
            t0 = std::chrono::steady_clock::now();
            if (auto v = vision::grayCodeView(frames, truth.camera, session.board, code)) views.push_back(*v);
            r.detectSeconds += since(t0);
        }
        if (!grayDir.empty())
            drivers::writeFileAtomic(grayDir + "/procam.yml",
                                     vision::serializeGrayCodeRecording({truth.camera, session.board, code, poses}));
        std::string why;
        const auto t0 = std::chrono::steady_clock::now();
        const auto s = vision::solveGrayCode(truth.camera, code.width, code.height, session.board, views, {}, &why);
        r.solveMs = 1e3 * since(t0);
        if (s) {
            r.poses = s->views;
            r.points = s->points;
            r.heldOutMeanPx = s->heldOutMeanPx;
            r.heldOutMaxPx = s->heldOutMaxPx;
            r.truth = sim::pairError(truth, s->pair);
        } else {
            r.error = why;
        }
        runs.push_back(r);
    }

    if (json) {
        nlohmann::json out = nlohmann::json::array();
        for (const MethodRun& r : runs) {
            nlohmann::json j = {{"method", r.method},
                                {"poses", r.poses},
                                {"frames_per_pose", r.framesPerPose},
                                {"points", r.points},
                                {"held_out_mean_px", r.heldOutMeanPx},
                                {"held_out_max_px", r.heldOutMaxPx},
                                {"back_projection_mean_px", r.truth.backProjectionMeanPx},
                                {"back_projection_worst_px", r.truth.backProjectionWorstPx},
                                {"r_error_deg", r.truth.rotationDeg},
                                {"t_error_mm", r.truth.translationMm},
                                {"render_s", r.renderSeconds},
                                {"detect_s", r.detectSeconds},
                                {"solve_ms", r.solveMs}};
            if (!r.error.empty()) j["error"] = r.error;
            out.push_back(j);
        }
        std::printf("%s\n", out.dump().c_str());
        return 0;
    }
    std::printf("camera %dx%d, %d poses, noise %.1f, seed %llu, board %dx%d of %.3f m, %s\n", width, height, poses,
                noise, static_cast<unsigned long long>(seed), session.board.inner.width, session.board.inner.height,
                session.board.squareMetres, holding.tremor ? "held by hand" : "at rest");
    std::printf("| method | poses | frames a pose | points | held-out mean / max | truth: back-projection mean / "
                "worst | R error | t error | detect | solve |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for (const MethodRun& r : runs) {
        if (!r.error.empty()) {
            std::printf("| %s | failed: %s |\n", r.method.c_str(), r.error.c_str());
            continue;
        }
        std::printf("| %s | %d | %d | %d | %.3f / %.3f px | %.3f / %.3f px | %.4f deg | %.2f mm | %.2f s | %.0f ms |\n",
                    r.method.c_str(), r.poses, r.framesPerPose, r.points, r.heldOutMeanPx, r.heldOutMaxPx,
                    r.truth.backProjectionMeanPx, r.truth.backProjectionWorstPx, r.truth.rotationDeg,
                    r.truth.translationMm, r.detectSeconds, r.solveMs);
    }
    return 0;
}

}  // namespace keystone::tool
