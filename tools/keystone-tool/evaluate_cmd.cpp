// keystone-tool evaluate: scores a trace (keystoned --replay ... --trace) of
// a scene directory against the scene's truth.jsonl, with the figures the
// planar pipeline is gated on. Works for any scene that carries a truth
// file: simulated ones, or recorded ones surveyed independently.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivers/files.hpp"
#include "drivers/replay_source.hpp"
#include "sim/evaluation.hpp"
#include "tools/keystone-tool/commands.hpp"
#include "vision/calibration.hpp"

namespace keystone::tool {

namespace {

std::map<int, nlohmann::json> readJsonLines(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error("Failed to open " + path);
    std::map<int, nlohmann::json> out;
    std::string line;
    int lineNo = 0;
    while (std::getline(in, line)) {
        ++lineNo;
        if (line.empty()) continue;
        nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
        if (j.is_discarded() || !j.contains("frame") || !j["frame"].is_number_integer())
            throw std::runtime_error(path + ":" + std::to_string(lineNo) + ": not a JSON object with an integer frame");
        const int frame = j["frame"].get<int>();
        out[frame] = std::move(j);
    }
    return out;
}

vision::Plane planeOf(const nlohmann::json& j) {
    const auto& n = j.at("n");
    vision::Plane p;
    p.n = Eigen::Vector3d(n.at(0).get<double>(), n.at(1).get<double>(), n.at(2).get<double>());
    p.d = j.at("d").get<double>();
    return p;
}

Eigen::Matrix3d matrixOf(const nlohmann::json& a) {
    Eigen::Matrix3d H;
    for (int i = 0; i < 9; ++i) H(i / 3, i % 3) = a.at(static_cast<size_t>(i)).get<double>();
    return H;
}

double percentile(std::vector<double> v, double p) {
    if (v.empty()) return NAN;
    std::sort(v.begin(), v.end());
    return v[static_cast<size_t>(std::min<double>(static_cast<double>(v.size() - 1), p * static_cast<double>(v.size())))];
}

}  // namespace

int runEvaluate(int argc, char** argv) {
    std::string sceneDir, tracePath;
    int skip = 15;
    bool perFrame = false;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) throw std::invalid_argument(arg + " needs a value");
            return argv[++i];
        };
        if (arg == "--scene") sceneDir = value();
        else if (arg == "--trace") tracePath = value();
        else if (arg == "--skip") skip = std::stoi(value());
        else if (arg == "--per-frame") perFrame = true;
        else throw std::invalid_argument("unknown argument '" + arg + "'");
    }
    if (sceneDir.empty() || tracePath.empty())
        throw std::invalid_argument("usage: evaluate --scene DIR --trace FILE [--skip N] [--per-frame]");
    const std::string calibration = sceneDir + "/calibration.yml";
    const vision::ProCamPair pair = vision::parseCalibration(drivers::readFile(calibration), calibration);
    const drivers::SceneInfo scene = drivers::loadSceneInfo(sceneDir + "/scene.yml");
    const auto truth = readJsonLines(sceneDir + "/truth.jsonl");
    const auto trace = readJsonLines(tracePath);

    int judged = 0, tracked = 0;
    std::vector<double> corner, angle, aspect, area, ms;
    bool inside = true;
    for (const auto& [frame, t] : truth) {
        if (!t.contains("plane")) throw std::runtime_error(sceneDir + "/truth.jsonl: frame " + std::to_string(frame) + " has no plane (not a planar scene)");
        const auto it = trace.find(frame);
        if (it != trace.end() && it->second.contains("ms")) ms.push_back(it->second["ms"].get<double>());
        if (frame < skip) continue;
        ++judged;
        if (it == trace.end() || it->second.value("state", "") != "tracking" || !it->second.contains("plane")) continue;
        ++tracked;
        const vision::Plane truePlane = planeOf(t["plane"]);
        corner.push_back(sim::cornerErrorPx(pair, planeOf(it->second["plane"]), truePlane));
        const auto q = sim::rectangleQuality(pair, truePlane, matrixOf(it->second["prewarp"]), scene.contentWidth,
                                             scene.contentHeight, scene.greenFramePx);
        angle.push_back(q.maxAngleErrorDeg);
        aspect.push_back(q.aspectError);
        area.push_back(q.areaRatio);
        inside = inside && q.insideProjector;
        if (perFrame)
            std::printf("{\"frame\": %d, \"corner_error_px\": %.4f, \"angle_error_deg\": %.3f, \"aspect_error\": %.5f, "
                        "\"area_ratio\": %.4f, \"inside\": %s}\n",
                        frame, corner.back(), q.maxAngleErrorDeg, q.aspectError, q.areaRatio,
                        q.insideProjector ? "true" : "false");
    }
    const auto mean = [](const std::vector<double>& v) {
        return v.empty() ? NAN : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
    };
    double sd = 0;
    for (double c : corner) sd += (c - mean(corner)) * (c - mean(corner));
    sd = corner.size() > 1 ? std::sqrt(sd / static_cast<double>(corner.size() - 1)) : 0;
    nlohmann::json out = {
        {"frames", truth.size()},
        {"judged", judged},
        {"tracked_fraction", judged ? static_cast<double>(tracked) / judged : 0.0},
        {"corner_error_px", {{"mean", mean(corner)}, {"std", sd}}},
        {"angle_error_deg", {{"median", percentile(angle, 0.5)}, {"p95", percentile(angle, 0.95)}}},
        {"aspect_error", {{"max", aspect.empty() ? NAN : *std::max_element(aspect.begin(), aspect.end())}}},
        {"area_ratio", {{"min", area.empty() ? NAN : *std::min_element(area.begin(), area.end())}}},
        {"always_inside_projector", inside},
        {"ms", {{"median", percentile(ms, 0.5)}}},
    };
    std::printf("%s\n", out.dump().c_str());
    return 0;
}

}  // namespace keystone::tool
