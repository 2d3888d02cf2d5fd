// The replay of a scene directory (CONVENTIONS.md): the frames a board
// recorded in the field, or a simulated session, one after the other.
#pragma once

#include <string>

#include "drivers/frame_source.hpp"
#include "vision/camera.hpp"

namespace keystone::drivers {

struct SceneInfo {
    double frameRate = 30;
    int greenFramePx = 0;
    int contentWidth = 0;
    int contentHeight = 0;
};

// The ranges scene.yml's numbers must lie in: those of the daemon's own
// configuration (camera.frame_rate, content.*), which a recording writes.
struct SceneLimits {
    double minFrameRate = 1, maxFrameRate = 240;
    int maxGreenFramePx = 200;
    int minContentSize = 16, maxContentSize = 8192;
};
inline constexpr SceneLimits kSceneLimits{};

// Parses DIR/scene.yml. Throws std::runtime_error "FILE: KEY: reason" for a
// key that is missing, not a number or out of its range.
SceneInfo loadSceneInfo(const std::string& path);

class ReplaySource final : public FrameSource {
public:
    // Opens DIR: reads and validates calibration.yml and scene.yml and
    // indexes frames/NNNNNN.png, which must be numbered from 0 without a gap
    // and be at least one. Throws std::runtime_error naming the file.
    explicit ReplaySource(const std::string& dir);

    std::string describe() const override { return "replay " + dir_; }
    // Throws std::runtime_error naming the file for a frame that cannot be
    // decoded or has the wrong size; the next call gives the frame after it.
    bool next(Frame* frame) override;

    const vision::ProCamPair& calibration() const { return pair_; }
    const SceneInfo& scene() const { return scene_; }
    int frameCount() const { return frameCount_; }

private:
    std::string dir_;
    vision::ProCamPair pair_;
    SceneInfo scene_;
    int frameCount_ = 0;
    int nextIndex_ = 0;
};

std::string framePath(const std::string& dir, int index);

}  // namespace keystone::drivers
