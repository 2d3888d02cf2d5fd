#include "sim/checkerboard_cases.hpp"

#include <Eigen/Geometry>
#include <numbers>
#include <stdexcept>

namespace keystone::sim {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Pose tilted(double yawDeg, double pitchDeg, double distance) {
    Pose p;
    p.R = (Eigen::AngleAxisd(yawDeg * kDeg, Eigen::Vector3d::UnitY()) *
           Eigen::AngleAxisd(pitchDeg * kDeg, Eigen::Vector3d::UnitX()))
              .toRotationMatrix();
    p.t = Eigen::Vector3d(0, 0, distance);
    return p;
}

// The scene's one projector, re-aimed after the surface pose changed.
void aim(CaptureScene& s, const Eigen::Vector3d& offset = Eigen::Vector3d(0.02, -0.12, 0.05), double throwRatio = 1.4) {
    const CaptureProjector old = s.projectors.front();
    CaptureProjector p = aimedProjector(s, {old.model.width, old.model.height}, offset, Eigen::Vector3d::Zero(), throwRatio);
    p.gain = old.gain;
    p.hotSpot = old.hotSpot;
    p.defocusSigmaPx = old.defocusSigmaPx;
    p.defocusPerDioptre = old.defocusPerDioptre;
    s.projectors.front() = p;
}

}  // namespace

CheckerboardCase checkerboardHardCase(const std::string& name, cv::Size camera) {
    CheckerboardCase c{name, {}};
    if (name == "cylinder") {
        c.scene = defaultCaptureScene(makeCylinderSurface(1.2), camera);
        c.scene.projectors.front().defocusPerDioptre = 10;
        c.scene.noiseSigma = 2.0;
    } else if (name == "curtain") {
        c.scene = defaultCaptureScene(makeCurtainSurface(0.035, 0.30), camera);
        c.scene.surfacePose = tilted(12, 0, 2.0);
        aim(c.scene, Eigen::Vector3d(0.25, -0.12, 0.05));
        c.scene.projectors.front().defocusSigmaPx = 1.2;
        c.scene.projectors.front().defocusPerDioptre = 25;
        c.scene.projectors.front().focusDistance += 0.25;
        c.scene.noiseSigma = 2.0;
    } else if (name == "folds") {
        // Deeper curtain folds (5 cm every 28 cm) seen at an angle, the
        // projector's defocus growing across them, the camera's vignetting:
        // both of OpenCV's detectors lose the board.
        c.scene = defaultCaptureScene(makeCurtainSurface(0.05, 0.28), camera);
        c.scene.surfacePose = tilted(12, 0, 2.0);
        aim(c.scene, Eigen::Vector3d(0.25, -0.12, 0.05));
        c.scene.projectors.front().defocusSigmaPx = 1.2;
        c.scene.projectors.front().defocusPerDioptre = 8;
        c.scene.projectors.front().focusDistance += 0.25;
        c.scene.vignetting = 0.5;
        c.scene.noiseSigma = 2.0;
    } else if (name == "window") {
        c.scene = defaultCaptureScene(makePlaneSurface(), camera);
        c.scene.surfacePose = tilted(-25, 8, 2.0);
        aim(c.scene);
        c.scene.ambient = 0.04;
        c.scene.daylight = 1.2;
        c.scene.daylightFalloff = 0.9;
        c.scene.noiseSigma = 2.0;
    } else if (name == "hotspot") {
        c.scene = defaultCaptureScene(makeCylinderSurface(2.5), camera);
        c.scene.projectors.front().hotSpot = 0.85;
        c.scene.projectors.front().gain = 1.6;
        c.scene.vignetting = 0.5;
        c.scene.ambient = 0.01;
        c.scene.noiseSigma = 2.5;
    } else if (name == "dark") {
        c.scene = defaultCaptureScene(makePlaneSurface(), camera);
        c.scene.surfacePose = tilted(15, -6, 2.2);
        aim(c.scene);
        c.scene.ambient = 0.0;
        c.scene.projectors.front().gain = 0.05;
        c.scene.noiseSigma = 6.0;
    } else if (name == "dim") {
        c.scene = defaultCaptureScene(makeCylinderSurface(1.6), camera);
        c.scene.ambient = 0.55;
        c.scene.projectors.front().gain = 0.12;
        c.scene.noiseSigma = 2.0;
    } else if (name == "distorted") {
        c.scene = defaultCaptureScene(makePlaneSurface(), camera);
        c.scene.camera.distortion = {-0.28, 0.09, 0.0, 0.0, 0.0};
        c.scene.surfacePose = tilted(20, 15, 1.8);
        aim(c.scene, Eigen::Vector3d(0.02, -0.12, 0.05), 1.0);
        c.scene.noiseSigma = 2.0;
    } else {
        throw std::invalid_argument("no checkerboard case '" + name + "'");
    }
    return c;
}

std::vector<CheckerboardCase> checkerboardHardCases(cv::Size camera) {
    std::vector<CheckerboardCase> out;
    for (const char* name : {"cylinder", "curtain", "folds", "window", "hotspot", "dark", "dim", "distorted"})
        out.push_back(checkerboardHardCase(name, camera));
    return out;
}

CaptureScene viewerRigScene(cv::Size projector, int projectors) {
    if (projectors < 1 || projectors > 2) throw std::invalid_argument("viewerRigScene: one or two projectors");
    if (projectors == 1) {
        CaptureScene scene = defaultCaptureScene(makeCylinderSurface(1.2), {640, 480});
        scene.projectors.front() =
            aimedProjector(scene, projector, Eigen::Vector3d(0.02, -0.12, 0.05), Eigen::Vector3d::Zero());
        return scene;
    }
    CaptureScene scene = defaultCaptureScene(makeCylinderSurface(2.5), {640, 480});
    scene.projectors.clear();
    for (const double side : {-1.0, 1.0})
        scene.projectors.push_back(aimedProjector(scene, projector, Eigen::Vector3d(0.3 * side, -0.12, 0.05),
                                                  Eigen::Vector3d(0.22 * side, 0, 0), 1.9));
    return scene;
}

}  // namespace keystone::sim
