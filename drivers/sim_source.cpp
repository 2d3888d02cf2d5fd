#include "drivers/sim_source.hpp"

namespace keystone::drivers {

SimSource::SimSource(const SimSourceOptions& options)
    : options_(options), scenario_(sim::makeScenario(options.scenario, options.scenarioOptions)) {
    const auto& proj = scenario_.rig.pair().projector;
    projectorImage_ = sim::composeProjectorImage(scenario_.content, proj.width, proj.height, scenario_.greenFramePx);
    // The first render builds the rig's tables (camera rays, wall texture,
    // vignetting): seconds in a sanitizer build. Done here, before the
    // daemon's loop runs, so that no signal or client waits for it; the
    // frame is kept as the first one delivered.
    if (scenario_.frameCount() > 0) first_ = scenario_.renderFrame(0, projectorImage_);
}

std::string SimSource::describe() const {
    return "simulated rig, scenario " + options_.scenario + (options_.loop ? " (looping)" : "");
}

void SimSource::setProjectorImage(const cv::Mat& image) {
    const auto& proj = scenario_.rig.pair().projector;
    if (image.empty() || image.cols != proj.width || image.rows != proj.height || image.type() != CV_8UC3) return;
    projectorImage_ = image;
    first_.release();
}

void SimSource::skip(uint64_t frames) { tick_ += frames; }

bool SimSource::next(Frame* frame) {
    const auto count = static_cast<uint64_t>(scenario_.frameCount());
    if (count == 0) return false;
    if (!options_.loop && tick_ - origin_ >= count) return false;
    const int index = static_cast<int>((tick_ - origin_) % count);
    if (index == 0 && !first_.empty()) frame->image = first_;
    else frame->image = scenario_.renderFrame(index, projectorImage_);
    first_.release();
    frame->sequence = sequence_++;
    // Simulated time, not wall time: the tracker's motion model then sees
    // the scenario's own frame spacing even when the host is slow.
    frame->timestamp = static_cast<double>(tick_) / scenario_.frameRate;
    ++tick_;
    return true;
}

}  // namespace keystone::drivers
