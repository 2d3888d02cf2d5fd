#include "daemon/display.hpp"

#include "drivers/sim_source.hpp"

namespace keystone::daemon {

void SimProjectorDisplay::show(const cv::Mat& projectorImage) { source_.setProjectorImage(projectorImage); }

}  // namespace keystone::daemon
