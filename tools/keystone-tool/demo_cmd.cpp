// keystone-tool demo: the closed loop on the simulated rig. A hand-held
// projector sweeps across a tilted wall; each camera frame goes through the
// planar pipeline and the pre-warp it yields is what the projector shows
// for the next frame. Writes a contact sheet of what the wall shows without
// and with correction, seen by someone facing it, and prints the measured
// rectangle error.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/evaluation.hpp"
#include "sim/scenario.hpp"
#include "tools/keystone-tool/commands.hpp"
#include "vision/planar/tracker.hpp"
#include "vision/rectangle.hpp"

namespace keystone::tool {

namespace {

// What someone facing the wall sees: the camera frame resampled onto the
// true wall plane, upright (the wall's horizontal along x), centred on the
// projector's footprint. The camera itself sits beside the projector and
// sees every picture nearly as the projector drew it; only this view shows
// whether the picture on the wall is rectangular.
cv::Mat frontalView(const cv::Mat& camera, const vision::ProCamPair& pair, const vision::Plane& wall) {
    const vision::PlaneFrame frame = vision::PlaneFrame::upright(wall);
    const double W = pair.projector.width, H = pair.projector.height;
    Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
    for (const Eigen::Vector2d& xp : {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(W - 0.5, -0.5),
                                     Eigen::Vector2d(W - 0.5, H - 0.5), Eigen::Vector2d(-0.5, H - 0.5)}) {
        Eigen::Vector3d X;
        if (!pair.castProjectorRay(xp, wall, &X)) continue;
        const Eigen::Vector2d uv = frame.toPlane(X);
        lo = lo.cwiseMin(uv);
        hi = hi.cwiseMax(uv);
    }
    const Eigen::Vector2d centre = 0.5 * (lo + hi);
    const double span = 1.25 * std::max((hi - lo).x() / camera.cols, (hi - lo).y() / camera.rows);
    cv::Mat mapX(camera.rows, camera.cols, CV_32F), mapY(camera.rows, camera.cols, CV_32F);
    for (int y = 0; y < camera.rows; ++y)
        for (int x = 0; x < camera.cols; ++x) {
            const Eigen::Vector2d uv = centre + span * Eigen::Vector2d(x - camera.cols / 2.0, y - camera.rows / 2.0);
            const Eigen::Vector2d px = pair.camera.project(frame.toCamera(uv));
            mapX.at<float>(y, x) = static_cast<float>(px.x());
            mapY.at<float>(y, x) = static_cast<float>(px.y());
        }
    cv::Mat out;
    cv::remap(camera, out, mapX, mapY, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    return out;
}

void label(cv::Mat& img, const std::string& text) {
    cv::putText(img, text, {8, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
    cv::putText(img, text, {8, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
}

}  // namespace

int runDemo(int argc, char** argv) {
    std::string out = "demo-out";
    std::string scenario = "handheld";
    int frames = 300;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) throw std::invalid_argument(arg + " needs a value");
            return argv[++i];
        };
        if (arg == "--out") out = value();
        else if (arg == "--scenario") scenario = value();
        else if (arg == "--frames") frames = std::stoi(value());
        else throw std::invalid_argument("unknown argument '" + arg + "'");
    }
    sim::ScenarioOptions options;
    options.frames = frames;
    const sim::Scenario scene = sim::makeScenario(scenario, options);
    const auto& pair = scene.rig.pair();
    const vision::TrackerConfig cfg = sim::trackerConfigFor(scene);
    vision::PlanarTracker tracker(pair, cfg);

    std::optional<Eigen::Matrix3d> prewarp;  // none until the first lock
    std::vector<cv::Mat> sheetRows;
    std::vector<double> angleErrors;
    const int every = std::max(1, scene.frameCount() / 5);
    for (int i = 0; i < scene.frameCount(); ++i) {
        const cv::Mat projected = sim::composeProjectorImage(scene.content, pair.projector.width, pair.projector.height,
                                                             scene.greenFramePx, prewarp);
        const cv::Mat camera = scene.renderFrame(i, projected);
        const auto result = tracker.process(camera, i / scene.frameRate);
        if (prewarp) {
            const auto q = sim::rectangleQuality(pair, scene.truthPlane(i), *prewarp, cfg.contentWidth,
                                                 cfg.contentHeight, cfg.greenFramePx);
            if (q.valid) angleErrors.push_back(q.maxAngleErrorDeg);
        }
        if (i % static_cast<int>(scene.frameRate) == 0)
            std::printf("t=%5.1fs state=%-9s edge points %3d residual %.2f px\n", i / scene.frameRate,
                        vision::toString(result.state), result.edgePoints, result.residualPx);
        if (i % every == every / 2) {
            const vision::Plane wall = scene.truthPlane(i);
            cv::Mat before = frontalView(scene.renderFrame(i), pair, wall);
            cv::Mat after = frontalView(camera, pair, wall);
            label(before, "uncorrected, t=" + std::to_string(i / static_cast<int>(scene.frameRate)) + "s (facing the wall)");
            label(after, "corrected by keystoned");
            cv::Mat row;
            cv::hconcat(before, after, row);
            sheetRows.push_back(row);
        }
        if (result.correction) prewarp = result.correction->prewarp;
    }
    cv::Mat sheet;
    cv::vconcat(sheetRows, sheet);
    std::filesystem::create_directories(out);
    const std::string path = out + "/contact-sheet.png";
    if (!cv::imwrite(path, sheet)) throw std::runtime_error("Failed to write " + path);
    std::sort(angleErrors.begin(), angleErrors.end());
    if (!angleErrors.empty())
        std::printf("rectangle on the wall: corner angle error median %.2f deg, 95th percentile %.2f deg (%zu frames)\n",
                    angleErrors[angleErrors.size() / 2], angleErrors[angleErrors.size() * 95 / 100],
                    angleErrors.size());
    std::printf("wrote %s\n", path.c_str());
    return 0;
}

}  // namespace keystone::tool
