// Fixtures of the surface-fit tests: a viewer camera (1024x768 like the
// seed's, or smaller) looking at a projector's light on a concave cylinder
// or a curtain, the truth projector px -> camera px by ray casting, and the
// pattern's inner corner grid.
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "sim/rig.hpp"

namespace keystone::vision::surface::testing {

enum class Shape { Plane, Cylinder, Curtain };

struct ViewerScene {
    std::shared_ptr<sim::Rig> rig;
    sim::Pose wall;
};

// The viewer camera at the origin; the projector `projectorOffset` metres
// beside it (camera frame), turned to look at the wall 2.5 m away.
// `cameraScale` scales the 1024x768 camera (focal length `focal` px at 1).
inline ViewerScene makeViewerScene(Shape shape, Eigen::Vector3d projectorOffset = {0.45, 0.2, 0.15},
                                   double cameraScale = 1.0, double aimX = 0.0, double focal = 1000,
                                   double cylinderRadius = 1.6) {
    vision::ProCamPair pair;
    pair.camera.width = static_cast<int>(std::lround(1024 * cameraScale));
    pair.camera.height = static_cast<int>(std::lround(768 * cameraScale));
    const double f = focal * cameraScale;
    pair.camera.K << f, 0, pair.camera.width / 2.0 - 0.5, 0, f, pair.camera.height / 2.0 - 0.5, 0, 0, 1;
    pair.camera.distortion = {-0.04, 0.01, 0, 0, 0};
    pair.projector.width = 854;
    pair.projector.height = 480;
    pair.projector.K << 1150.0, 0, 426.5, 0, 1150.0, 239.5, 0, 0, 1;
    // Projector axis towards the aim point (camera frame), aimX metres to the
    // side of the viewer's axis on the nominal wall.
    const Eigen::Vector3d aim(aimX, 0, 2.5);
    const Eigen::Vector3d z = (aim - projectorOffset).normalized();
    const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d Rpc;  // rows: projector axes in the camera frame
    Rpc.row(0) = x.transpose();
    Rpc.row(1) = y.transpose();
    Rpc.row(2) = z.transpose();
    pair.R = Rpc;
    pair.t = -Rpc * projectorOffset;

    std::unique_ptr<sim::Surface> surface;
    sim::Pose wall;
    wall.t = Eigen::Vector3d(0, 0, 2.5);
    switch (shape) {
        case Shape::Plane: surface = sim::makePlaneSurface(); break;
        case Shape::Cylinder: surface = sim::makeCylinderSurface(cylinderRadius); break;
        case Shape::Curtain:
            // Folds 0.45 m apart, 3 cm deep, fading slowly along the height.
            surface = sim::makeHeightFieldSurface(0.03, 0.45, 4.0);
            wall.t = Eigen::Vector3d(0, -1.0, 2.5);  // the wall's y = 1 m in front of the viewer
            break;
    }
    sim::WallLook look;
    look.pictureFrame = false;
    look.doorEdge = false;
    look.textureContrast = 0;
    sim::RigOptics optics;
    optics.noiseSigma = 0;
    optics.ambient = 0;
    optics.vignetting = 0;
    return {std::make_shared<sim::Rig>(pair, std::move(surface), look, optics), wall};
}

// Inner corners of a cols x rows checkerboard with the given margin (fraction
// of the projector size), row-major, projector px.
inline std::vector<Eigen::Vector2d> gridCorners(cv::Size projector, cv::Size inner, double margin = 0.08) {
    std::vector<Eigen::Vector2d> out;
    const double x0 = margin * projector.width - 0.5, x1 = (1 - margin) * projector.width - 0.5;
    const double y0 = margin * projector.height - 0.5, y1 = (1 - margin) * projector.height - 0.5;
    for (int r = 0; r < inner.height; ++r)
        for (int c = 0; c < inner.width; ++c)
            out.emplace_back(x0 + (x1 - x0) * c / (inner.width - 1), y0 + (y1 - y0) * r / (inner.height - 1));
    return out;
}

// Truth camera positions of projector points, with Gaussian noise.
inline std::vector<Eigen::Vector2d> truthCamera(const ViewerScene& s, const std::vector<Eigen::Vector2d>& proj,
                                                double noiseSigma = 0, unsigned seed = 1) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0, noiseSigma > 0 ? noiseSigma : 1);
    std::vector<Eigen::Vector2d> out;
    for (const auto& p : proj) {
        Eigen::Vector2d c = *s.rig->projectorToCamera(p, s.wall);
        if (noiseSigma > 0) c += Eigen::Vector2d(noise(rng), noise(rng)) * 1.0;
        out.push_back(c);
    }
    return out;
}

}  // namespace keystone::vision::surface::testing
