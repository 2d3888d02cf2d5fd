// `keystoned --replay DIR --trace OUT.jsonl`: plays a scene directory through
// the planar pipeline as fast as it can, with no display.
#pragma once

#include <string>

#include "vision/planar/tracker.hpp"

namespace keystone::daemon {

struct ReplayOptions {
    std::string sceneDir;
    std::string tracePath;  // "-" for stdout
    vision::FilterScalar scalar = vision::FilterScalar::Float;
};

// Returns the process exit status; errors are thrown as std::runtime_error
// with a message naming the file.
int runReplay(const ReplayOptions& options);

}  // namespace keystone::daemon
