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

// Parses DIR/scene.yml. Throws std::runtime_error "FILE: KEY: reason".
SceneInfo loadSceneInfo(const std::string& path);

class ReplaySource final : public FrameSource {
public:
    // Opens DIR: reads and validates calibration.yml and scene.yml and
    // indexes frames/NNNNNN.png, which must be numbered from 0 without a gap
    // and be at least one. Throws std::runtime_error naming the file.
    explicit ReplaySource(const std::string& dir);

    std::string describe() const override { return "replay " + dir_; }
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
