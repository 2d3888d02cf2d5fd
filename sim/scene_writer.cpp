// Replay scene directories (CONVENTIONS.md, "Replay scene directory"), plus
// the simulator's ground truth in truth.jsonl.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <system_error>

#include "sim/scenario.hpp"
#include "vision/homography.hpp"

namespace keystone::sim {

namespace {

namespace fs = std::filesystem;

cv::Mat toMat(const Eigen::MatrixXd& m) {
    cv::Mat out(static_cast<int>(m.rows()), static_cast<int>(m.cols()), CV_64F);
    for (int r = 0; r < out.rows; ++r)
        for (int c = 0; c < out.cols; ++c) out.at<double>(r, c) = m(r, c);
    return out;
}

// FileStorage reports failures by exception (cv::Exception) or a false
// isOpened(); both become one runtime_error naming the file.
void writeCalibration(const vision::ProCamPair& pair, const fs::path& path) {
    try {
        cv::FileStorage fsOut(path.string(), cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
        if (!fsOut.isOpened()) throw std::runtime_error("Failed to open " + path.string() + " for writing");
        const auto& k = pair.camera.distortion;
        fsOut << "camera_width" << pair.camera.width << "camera_height" << pair.camera.height;
        fsOut << "camera_matrix" << toMat(pair.camera.K);
        fsOut << "camera_distortion" << (cv::Mat_<double>(1, 5) << k.k1, k.k2, k.p1, k.p2, k.k3);
        fsOut << "projector_width" << pair.projector.width << "projector_height" << pair.projector.height;
        fsOut << "projector_matrix" << toMat(pair.projector.K);
        fsOut << "R" << toMat(pair.R) << "t" << toMat(pair.t);
        fsOut.release();
    } catch (const cv::Exception& e) {
        throw std::runtime_error("Failed to write " + path.string() + ": " + e.what());
    }
}

void writeSceneInfo(const Scenario& scenario, const fs::path& path) {
    try {
        cv::FileStorage fsOut(path.string(), cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
        if (!fsOut.isOpened()) throw std::runtime_error("Failed to open " + path.string() + " for writing");
        fsOut << "frame_rate" << scenario.frameRate << "green_frame_px" << scenario.greenFramePx;
        fsOut << "content_width" << scenario.content.cols << "content_height" << scenario.content.rows;
        // Extra keys (ignored by readers of the contract): what was simulated.
        fsOut << "effects" << scenario.effects;
        fsOut << "exposure_ms" << scenario.rig.optics().exposureMs << "readout_ms" << scenario.rig.optics().readoutMs;
        fsOut.release();
    } catch (const cv::Exception& e) {
        throw std::runtime_error("Failed to write " + path.string() + ": " + e.what());
    }
}

nlohmann::json flatten(const Eigen::MatrixXd& m) {
    nlohmann::json a = nlohmann::json::array();
    for (Eigen::Index r = 0; r < m.rows(); ++r)
        for (Eigen::Index c = 0; c < m.cols(); ++c) a.push_back(m(r, c));
    return a;
}

nlohmann::json truthLine(const Scenario& scenario, int i) {
    const Pose& pose = scenario.wallPoses[static_cast<size_t>(i)];
    const vision::ProCamPair& pair = scenario.rig.pair();
    nlohmann::json line;
    line["frame"] = i;
    line["time"] = scenario.frameTime(i);  // capture: the middle row's mid-exposure, where the truth is
    line["timestamp"] = scenario.timestamp(i);  // what the camera reported
    line["wall_pose"] = {{"R", flatten(pose.R)}, {"t", flatten(pose.t)}};
    if (scenario.rig.surface().isPlanar()) {
        const vision::Plane plane = scenario.truthPlane(i);
        line["plane"] = {{"n", flatten(plane.n)}, {"d", plane.d}};
        line["H_cam_proj"] = flatten(vision::planeInducedHomography(pair, plane));
    }
    const double w = pair.projector.width, h = pair.projector.height;
    nlohmann::json corners = nlohmann::json::array();
    for (const Eigen::Vector2d& xp : {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(w - 0.5, -0.5),
                                     Eigen::Vector2d(w - 0.5, h - 0.5), Eigen::Vector2d(-0.5, h - 0.5)}) {
        const auto xc = scenario.rig.projectorToCamera(xp, pose);
        corners.push_back(xc ? nlohmann::json::array({xc->x(), xc->y()}) : nlohmann::json(nullptr));
    }
    line["proj_corners_cam"] = std::move(corners);
    return line;
}

}  // namespace

void writeScene(const Scenario& scenario, const std::string& dir) {
    const fs::path root(dir);
    const fs::path frames = root / "frames";
    std::error_code ec;
    fs::create_directories(frames, ec);
    if (ec) throw std::runtime_error("Failed to create " + frames.string() + ": " + ec.message());

    writeCalibration(scenario.calibrationPair(), root / "calibration.yml");
    writeSceneInfo(scenario, root / "scene.yml");

    const fs::path truthPath = root / "truth.jsonl";
    std::ofstream truth(truthPath, std::ios::out | std::ios::trunc);
    if (!truth) throw std::runtime_error("Failed to open " + truthPath.string() + " for writing");

    const auto& proj = scenario.rig.pair().projector;
    const cv::Mat projectorImage = composeProjectorImage(scenario.content, proj.width, proj.height, scenario.greenFramePx);
    for (int i = 0; i < scenario.frameCount(); ++i) {
        char name[32];
        std::snprintf(name, sizeof name, "%06d.png", i);
        const fs::path framePath = frames / name;
        bool ok = false;
        try {
            ok = cv::imwrite(framePath.string(), scenario.renderFrame(i, projectorImage));
        } catch (const cv::Exception& e) {
            throw std::runtime_error("Failed to write " + framePath.string() + ": " + e.what());
        }
        if (!ok) throw std::runtime_error("Failed to write " + framePath.string());
        truth << truthLine(scenario, i).dump() << '\n';
    }
    truth.flush();
    if (!truth) throw std::runtime_error("Failed to write " + truthPath.string());
}

}  // namespace keystone::sim
