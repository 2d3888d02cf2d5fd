// The hard cases of the projected checkerboard, at the seed's 1024x768: the
// conditions the corner detector must survive, each a capture scene of one
// projector showing a board.
#pragma once

#include <string>
#include <vector>

#include "sim/checkerboard_capture.hpp"

namespace keystone::sim {

struct CheckerboardCase {
    std::string name;
    CaptureScene scene;
};

// cylinder (concave, r = 1.2 m), curtain (folds 3.5 cm deep every 30 cm, strong
// defocus),
// window (daylight gradient on a tilted wall), hotspot (bright centre, dim
// corners), dark (dark room, heavy noise), dim (faint projection in a bright
// room), distorted (strong barrel lens, tilted wall).
std::vector<CheckerboardCase> checkerboardHardCases(cv::Size camera = {1024, 768});
CheckerboardCase checkerboardHardCase(const std::string& name, cv::Size camera = {1024, 768});

}  // namespace keystone::sim
