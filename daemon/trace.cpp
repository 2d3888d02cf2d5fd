#include "daemon/trace.hpp"

namespace keystone::daemon {

nlohmann::json toJson(const Eigen::Matrix3d& H) {
    nlohmann::json a = nlohmann::json::array();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) a.push_back(H(r, c));
    return a;
}

nlohmann::json traceLine(uint64_t frame, const std::string& state, const vision::TrackResult& result,
                         int contentWidth, int contentHeight, double ms) {
    nlohmann::json j;
    j["frame"] = frame;
    j["state"] = state;
    if (result.state == vision::TrackState::Tracking && result.plane && result.correction) {
        const auto& n = result.plane->n;
        j["plane"] = {{"n", {n.x(), n.y(), n.z()}}, {"d", result.plane->d}};
        j["H_cam_proj"] = toJson(result.H_cam_proj);
        j["prewarp"] = toJson(result.correction->prewarp);
    }
    j["content"] = {contentWidth, contentHeight};
    j["ms"] = ms;
    return j;
}

}  // namespace keystone::daemon
