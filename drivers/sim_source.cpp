#include "drivers/sim_source.hpp"

namespace keystone::drivers {

SimSource::SimSource(const SimSourceOptions& options)
    : options_(options), scenario_(sim::makeScenario(options.scenario, options.scenarioOptions)) {
    const auto& proj = scenario_.rig.pair().projector;
    projectorImage_ = sim::composeProjectorImage(scenario_.content, proj.width, proj.height, scenario_.greenFramePx);
}

std::string SimSource::describe() const {
    return "simulated rig, scenario " + options_.scenario + (options_.loop ? " (looping)" : "");
}

void SimSource::setProjectorImage(const cv::Mat& image) {
    const auto& proj = scenario_.rig.pair().projector;
    if (image.empty() || image.cols != proj.width || image.rows != proj.height || image.type() != CV_8UC3) return;
    projectorImage_ = image;
}

void SimSource::skip(uint64_t frames) { tick_ += frames; }

bool SimSource::next(Frame* frame) {
    const auto count = static_cast<uint64_t>(scenario_.frameCount());
    if (count == 0) return false;
    if (!options_.loop && tick_ >= count) return false;
    const int index = static_cast<int>(tick_ % count);
    frame->image = scenario_.renderFrame(index, projectorImage_);
    frame->sequence = sequence_++;
    // Simulated time, not wall time: the tracker's motion model then sees
    // the scenario's own frame spacing even when the host is slow.
    frame->timestamp = static_cast<double>(tick_) / scenario_.frameRate;
    ++tick_;
    return true;
}

}  // namespace keystone::drivers
