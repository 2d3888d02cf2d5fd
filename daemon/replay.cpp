#include "daemon/replay.hpp"

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <stdexcept>

#include "daemon/trace.hpp"
#include "drivers/replay_source.hpp"

namespace keystone::daemon {

int runReplay(const ReplayOptions& options) {
    drivers::ReplaySource source(options.sceneDir);
    vision::TrackerConfig config;
    config.greenFramePx = source.scene().greenFramePx;
    config.contentWidth = source.scene().contentWidth;
    config.contentHeight = source.scene().contentHeight;
    config.scalar = options.scalar;
    vision::PlanarTracker tracker(source.calibration(), config);

    std::ofstream file;
    std::ostream* out = &std::cout;
    if (options.tracePath != "-") {
        file.open(options.tracePath, std::ios::out | std::ios::trunc);
        if (!file) throw std::runtime_error("Failed to open " + options.tracePath + " for writing");
        out = &file;
    }
    drivers::Frame frame;
    while (source.next(&frame)) {
        const auto start = std::chrono::steady_clock::now();
        const vision::TrackResult result = tracker.process(frame.image, frame.timestamp);
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
        *out << traceLine(frame.sequence, vision::toString(result.state), result, config.contentWidth,
                          config.contentHeight, ms)
                    .dump()
             << '\n';
    }
    out->flush();
    if (!*out) throw std::runtime_error("Failed to write " + options.tracePath);
    return 0;
}

}  // namespace keystone::daemon
