// keystone-tool calibrate-procam --captures DIR --out FILE.yml
// [--method crosses|graycode] [--json]: solves a recorded projector-camera
// session the way the daemon does, and writes the pair to FILE.yml
// atomically. DIR/procam.yml says which method recorded it: seed 000's
// crosses on a card (vision/procam_captures.hpp, what `keystonectl
// calibrate projector --record DIR` writes) or the Gray code over a printed
// board (vision/graycode_captures.hpp); --method, when given, must agree.
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivers/calibration_store.hpp"
#include "drivers/files.hpp"
#include "tools/keystone-tool/commands.hpp"
#include "vision/graycode_captures.hpp"
#include "vision/procam_captures.hpp"

namespace keystone::tool {

namespace {

cv::Mat readFrame(const std::string& path, const vision::CameraModel& camera) {
    cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
    if (image.empty()) throw std::runtime_error(path + ": not an image");
    if (image.cols != camera.width || image.rows != camera.height)
        throw std::runtime_error(path + ": " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                                 ", the camera is " + std::to_string(camera.width) + "x" + std::to_string(camera.height));
    return image;
}

nlohmann::json matrixJson(const Eigen::MatrixXd& x) {
    nlohmann::json a = nlohmann::json::array();
    for (int r = 0; r < x.rows(); ++r)
        for (int c = 0; c < x.cols(); ++c) a.push_back(x(r, c));
    return a;
}

int solveGrayCodeSession(const std::string& dir, const std::string& text, const std::string& outPath, bool json) {
    const std::string sessionPath = dir + "/procam.yml";
    const vision::GrayCodeRecording rec = vision::parseGrayCodeRecording(text, sessionPath);
    const int frames = rec.code.frameCount();
    std::vector<vision::GrayCodeView> views;
    for (int p = 0; p < rec.poses; ++p) {
        std::vector<cv::Mat> images;
        for (int f = 0; f < frames; ++f) {
            const std::string path = dir + "/" + vision::procamFrameName(p, f);
            if (!std::filesystem::exists(path))
                throw std::runtime_error(path + ": missing (pose " + std::to_string(p) + " needs " +
                                         std::to_string(frames) + " frames)");
            images.push_back(readFrame(path, rec.camera));
        }
        const auto view = vision::grayCodeView(images, rec.camera, rec.board, rec.code);
        if (!view) {
            std::fprintf(stderr, "calibrate-procam: pose %d: no board found, skipped\n", p);
            continue;
        }
        views.push_back(*view);
    }
    std::string why;
    const auto s = vision::solveGrayCode(rec.camera, rec.code.width, rec.code.height, rec.board, views, {}, &why);
    if (!s) throw std::runtime_error(dir + ": " + why);
    drivers::saveCalibrationFile(outPath, s->pair);
    if (json) {
        const nlohmann::json j = {{"method", "graycode"},
                                  {"poses", s->views},
                                  {"points", s->points},
                                  {"held_out", s->heldOut},
                                  {"held_out_mean_px", s->heldOutMeanPx},
                                  {"held_out_max_px", s->heldOutMaxPx},
                                  {"fit_rms_px", s->fitRmsPx},
                                  {"projector_matrix", matrixJson(s->pair.projector.K)},
                                  {"R", matrixJson(s->pair.R)},
                                  {"t", matrixJson(s->pair.t)}};
        std::printf("%s\n", j.dump().c_str());
    } else {
        std::printf("calibrated from %d poses (%d board corners, Gray code): held-out corners back-project %.3f px "
                    "mean, %.3f px max; fit %.3f px RMS; wrote %s\n",
                    s->views, s->points, s->heldOutMeanPx, s->heldOutMaxPx, s->fitRmsPx, outPath.c_str());
    }
    return 0;
}

}  // namespace

int runCalibrateProcam(int argc, char** argv) {
    std::string dir, outPath, method;
    bool json = false;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        const auto value = [&]() -> std::string {
            if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
            return argv[++i];
        };
        if (a == "--captures")
            dir = value();
        else if (a == "--out")
            outPath = value();
        else if (a == "--method")
            method = value();
        else if (a == "--json")
            json = true;
        else
            throw std::invalid_argument("unknown argument '" + a + "'");
    }
    if (dir.empty()) throw std::invalid_argument("--captures DIR is required");
    if (outPath.empty()) throw std::invalid_argument("--out FILE.yml is required");
    if (!method.empty() && method != "crosses" && method != "graycode")
        throw std::invalid_argument("--method must be crosses or graycode, not '" + method + "'");

    const std::string sessionPath = dir + "/procam.yml";
    const std::string text = drivers::readFile(sessionPath);
    const std::string recorded = vision::recordedMethod(text, sessionPath);
    if (!method.empty() && method != recorded)
        throw std::invalid_argument(sessionPath + ": a " + recorded + " session, not " + method);
    if (recorded == "graycode") return solveGrayCodeSession(dir, text, outPath, json);
    const vision::ProCamRecording rec = vision::parseProCamRecording(text, sessionPath);
    const int frames = 3 + rec.grid.bits();  // the patterns and the closing white frame
    std::vector<vision::ProCamView> views;
    std::vector<int> poseOf;  // per view, its pose in the recording
    for (int p = 0; p < rec.poses; ++p) {
        std::vector<cv::Mat> images;
        for (int f = 0; f < frames; ++f) {
            const std::string path = dir + "/" + vision::procamFrameName(p, f);
            if (!std::filesystem::exists(path)) {
                if (f + 1 == frames) break;  // the closing frame is optional
                throw std::runtime_error(path + ": missing (pose " + std::to_string(p) + " needs " +
                                         std::to_string(frames - 1) + " frames)");
            }
            images.push_back(readFrame(path, rec.camera));
        }
        const auto view = vision::recordedView(images, rec.camera, rec.grid);
        if (!view) {
            std::fprintf(stderr, "calibrate-procam: pose %d: no card found, skipped\n", p);
            continue;
        }
        views.push_back(*view);
        poseOf.push_back(p);
    }
    std::string why;
    const auto s = vision::solveProCam(rec.camera, rec.grid, rec.cardSize, views, {}, &why);
    if (!s) throw std::runtime_error(dir + ": " + why);
    std::vector<int> dropped;
    for (const int v : s->droppedViews) {
        dropped.push_back(poseOf[static_cast<size_t>(v)]);
        std::fprintf(stderr, "calibrate-procam: pose %d fits far worse than the others (the card out of the light?), "
                     "dropped\n", dropped.back());
    }
    drivers::saveCalibrationFile(outPath, s->pair);
    if (json) {
        const auto m = matrixJson;
        const nlohmann::json j = {{"method", "crosses"},
                                  {"poses", s->views},
                                  {"points", s->points},
                                  {"outliers", s->outliers},
                                  {"dropped_poses", dropped},
                                  {"held_out", s->heldOut},
                                  {"held_out_mean_px", s->heldOutMeanPx},
                                  {"held_out_max_px", s->heldOutMaxPx},
                                  {"fit_rms_camera_px", s->fitRmsCameraPx},
                                  {"projector_matrix", m(s->pair.projector.K)},
                                  {"R", m(s->pair.R)},
                                  {"t", m(s->pair.t)}};
        std::printf("%s\n", j.dump().c_str());
    } else {
        std::printf("calibrated from %d poses (%d crosses): held-out crosses back-project %.3f px mean, %.3f px max; "
                    "fit %.3f camera px RMS; wrote %s\n",
                    s->views, s->points, s->heldOutMeanPx, s->heldOutMaxPx, s->fitRmsCameraPx, outPath.c_str());
    }
    return 0;
}

}  // namespace keystone::tool
