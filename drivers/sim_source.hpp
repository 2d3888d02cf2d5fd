// The simulated rig as a FrameSource: a named scenario (sim/scenario.hpp)
// rendered frame by frame, closed loop. Whatever the daemon last gave
// setProjectorImage() is what the projector shows when the next camera frame
// is rendered, so the pre-warp the daemon computes is what it sees next.
#pragma once

#include <optional>
#include <string>

#include "drivers/frame_source.hpp"
#include "sim/scenario.hpp"

namespace keystone::drivers {

struct SimSourceOptions {
    std::string scenario = "still";
    sim::ScenarioOptions scenarioOptions;
    bool loop = true;  // start over after the last frame, else end
};

class SimSource final : public FrameSource {
public:
    // Throws std::invalid_argument for an unknown scenario name.
    explicit SimSource(const SimSourceOptions& options);

    std::string describe() const override;
    // Frames are always ready; the daemon paces them with a timer.
    bool next(Frame* frame) override;

    // The projector image (BGR8, projector size) for the frames to come.
    // Until the first call the projector shows the scenario's content in
    // the green frame, unwarped.
    void setProjectorImage(const cv::Mat& image);
    // Lets `frames` frames of simulated time pass unseen: the daemon calls it
    // for the ticks it dropped, so the simulated world keeps real time.
    void skip(uint64_t frames);
    // The scenario starts over from its first frame with the next one, as
    // a person starts a calibration session when the daemon asks for it:
    // what a calibration sees then does not depend on how long the daemon
    // ran before it began. Timestamps go on rising.
    void restartScript() { origin_ = tick_; }

    const sim::Scenario& scenario() const { return scenario_; }
    // The board's calibration (not the rig's true pair when its camera was
    // knocked since).
    const vision::ProCamPair& calibration() const { return scenario_.calibrationPair(); }

private:
    SimSourceOptions options_;
    sim::Scenario scenario_;
    cv::Mat projectorImage_;
    cv::Mat first_;  // frame 0, rendered by the constructor, until used or the projector image changes
    uint64_t sequence_ = 0;  // frames delivered
    uint64_t tick_ = 0;      // frames of simulated time, delivered or skipped
    uint64_t origin_ = 0;    // the tick the scenario's frame 0 was last at
};

}  // namespace keystone::drivers
