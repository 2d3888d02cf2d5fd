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
// defocus), folds (5 cm deep every 28 cm, defocus and vignetting),
// window (daylight gradient on a tilted wall), hotspot (bright centre, dim
// corners), dark (dark room, heavy noise), dim (faint projection in a bright
// room), distorted (strong barrel lens, tilted wall).
std::vector<CheckerboardCase> checkerboardHardCases(cv::Size camera = {1024, 768});
CheckerboardCase checkerboardHardCase(const std::string& name, cv::Size camera = {1024, 768});

// The simulated rig's viewer camera for the daemon's `calibrate surface`
// and the surface demo: 640x480, 2 m from a concave cylinder. With one
// projector of `projector` size the cylinder's radius is 1.2 m; with two
// side by side, 2.5 m: the projectors 0.6 m apart, aimed 0.22 m either side
// of the screen's centre, each image about 0.8 m wide there, so they
// overlap by some 45% of each image (a 16:9 picture fits inside one; the
// union holds an 8:3 one).
CaptureScene viewerRigScene(cv::Size projector, int projectors);

}  // namespace keystone::sim
