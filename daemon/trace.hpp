// The trace line of CONVENTIONS.md: one JSON object per processed frame.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "vision/planar/tracker.hpp"

namespace keystone::daemon {

// state: "searching", "tracking" or "paused"; result is the frame's
// pipeline output (plane, H_cam_proj and prewarp written when it tracks).
nlohmann::json traceLine(uint64_t frame, const std::string& state, const vision::TrackResult& result,
                         int contentWidth, int contentHeight, double ms);

nlohmann::json toJson(const Eigen::Matrix3d& H);

}  // namespace keystone::daemon
