// Scenes beyond the scenario defaults for the planar tracker's tests and
// benchmark, made from the simulator's own parts: another lens, a thinner
// frame, a brighter room, content green to the frame's inner edge, and
// what the camera sees drawn over (a green poster on the wall, a hand).
#pragma once

#include <functional>
#include <opencv2/imgproc.hpp>

#include "sim/scenario.hpp"
#include "vision/planar/tracker.hpp"

namespace keystone::planar_scenes {

struct SceneChange {
    int greenFramePx = 12;
    double k1 = NAN;            // camera radial distortion (NAN: the default pair's)
    double ambient = NAN;       // linear ambient light on the wall
    double focalScale = 1.0;    // camera focal length (a narrower lens: > 1)
    double principalShiftX = 0;  // camera principal point moved, px
    bool greenContentToEdge = false;
};

// Content of the inner frame's aspect whose right and top bands are green
// up to the edge (the frame's inner edge then has green on both sides).
inline cv::Mat greenToEdgeContent(int width, int height) {
    cv::Mat img(height, width, CV_8UC3, cv::Scalar(60, 60, 60));
    cv::rectangle(img, cv::Rect(width / 4, height / 4, width / 2, height / 2), cv::Scalar(200, 200, 200), cv::FILLED);
    cv::rectangle(img, cv::Rect(width - width / 6, 0, width / 6, height), cv::Scalar(20, 230, 20), cv::FILLED);
    cv::rectangle(img, cv::Rect(0, 0, width, height / 8), cv::Scalar(30, 210, 40), cv::FILLED);
    return img;
}

inline sim::Scenario makeScene(const std::string& name, int width, int frames, double noise, uint64_t seed,
                               const SceneChange& change) {
    sim::ScenarioOptions o;
    o.cameraWidth = width;
    o.cameraHeight = width * 3 / 4;
    o.frames = frames;
    o.noiseSigma = noise;
    o.seed = seed;
    sim::Scenario s = sim::makeScenario(name, o);
    s.greenFramePx = change.greenFramePx;
    vision::ProCamPair pair = s.rig.pair();
    if (!std::isnan(change.k1)) pair.camera.distortion.k1 = change.k1;
    pair.camera.K(0, 0) *= change.focalScale;
    pair.camera.K(1, 1) *= change.focalScale;
    pair.camera.K(0, 2) += change.principalShiftX;
    sim::RigOptics optics = s.rig.optics();
    if (!std::isnan(change.ambient)) optics.ambient = change.ambient;
    s.rig = sim::Rig(pair, sim::makePlaneSurface(), s.rig.look(), optics);
    if (change.greenContentToEdge) {
        const int w = pair.projector.width - 2 * change.greenFramePx, h = pair.projector.height - 2 * change.greenFramePx;
        s.content = greenToEdgeContent(w, h);
    }
    return s;
}

// A green poster on the wall beside the projection (drawn over the camera
// frame: a green quadrangle with sides like the frame's).
inline void drawPoster(cv::Mat* frame) {
    const int w = frame->cols, h = frame->rows;
    const std::vector<cv::Point> poster = {{w * 3 / 100, h * 30 / 100}, {w * 11 / 100, h * 31 / 100},
                                           {w * 11 / 100, h * 62 / 100}, {w * 3 / 100, h * 61 / 100}};
    cv::fillConvexPoly(*frame, poster, cv::Scalar(40, 190, 50), cv::LINE_AA);
}

// A hand (skin-coloured, no green excess) crossing the frame from the left:
// at `phase` 0..1 its centre runs from left to right along the lower side.
inline void drawHand(cv::Mat* frame, double phase) {
    const int w = frame->cols, h = frame->rows;
    const cv::Point centre(static_cast<int>(w * (0.1 + 0.8 * phase)), h * 8 / 10);
    cv::ellipse(*frame, centre, cv::Size(w / 14, h / 6), 10, 0, 360, cv::Scalar(110, 140, 200), cv::FILLED, cv::LINE_AA);
    cv::rectangle(*frame, cv::Rect(centre.x - w / 28, centre.y, w / 14, h), cv::Scalar(100, 130, 190), cv::FILLED);
}

}  // namespace keystone::planar_scenes
