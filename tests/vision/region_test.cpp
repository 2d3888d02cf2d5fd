#include <gtest/gtest.h>

#include <random>

#include "tests/vision/test_rig.hpp"
#include "vision/region.hpp"

namespace keystone::vision {
namespace {

// The projector image's outer corners cast onto `plane`, and where the camera
// sees them (undistorted pixels).
struct Truth {
    Quad2 proj, cam;
    Quad3 corners;
};

Truth project(const ProCamPair& pair, const Plane& plane, double margin = 12) {
    const double W = pair.projector.width, H = pair.projector.height;
    Truth t;
    t.proj = {Eigen::Vector2d(-0.5 + margin, -0.5 + margin), Eigen::Vector2d(W - 0.5 - margin, -0.5 + margin),
              Eigen::Vector2d(W - 0.5 - margin, H - 0.5 - margin), Eigen::Vector2d(-0.5 + margin, H - 0.5 - margin)};
    for (size_t i = 0; i < 4; ++i) {
        EXPECT_TRUE(pair.castProjectorRay(t.proj[i], plane, &t.corners[i]));
        t.cam[i] = pair.camera.projectUndistorted(t.corners[i]);
    }
    return t;
}

TEST(RecoverRegion, NoiseFreeIsExact) {
    const ProCamPair pair = testing::makePair();
    for (const Plane& plane : {testing::tiltedPlane(0, 0, 2.0), testing::tiltedPlane(0.45, -0.25, 1.3),
                               testing::tiltedPlane(-0.5, 0.35, 2.8)}) {
        const Truth t = project(pair, plane);
        for (double w : {0.0, 1.0, 100.0}) {
            const Region3D r = recoverRegion(pair, t.cam, t.proj, w);
            for (size_t i = 0; i < 4; ++i) EXPECT_LT((r.corners[i] - t.corners[i]).norm(), 1e-9) << "weight " << w;
            EXPECT_LT(testing::angleBetween(r.plane.n, plane.n), 1e-9);
            EXPECT_NEAR(r.plane.d, plane.d, 1e-9);
        }
        const Quad3 tri = triangulateCorners(pair, t.cam, t.proj);
        for (size_t i = 0; i < 4; ++i) EXPECT_LT((tri[i] - t.corners[i]).norm(), 1e-9);
    }
}

// With 0.5 px noise on the camera corners, the joint refinement with the
// co-planarity term estimates the plane better on average than a plane
// fitted to the per-corner SVD solutions.
TEST(RecoverRegion, CoplanarityBeatsPerCornerOnNoisyCorners) {
    const ProCamPair pair = testing::makePair();
    std::mt19937_64 rng(2024);
    std::normal_distribution<double> noise(0, 0.5);
    std::uniform_real_distribution<double> yaw(-0.5, 0.5), pitch(-0.35, 0.35), dist(1.0, 3.0);
    double errPerCorner = 0, errJoint = 0, errStrong = 0;
    int jointBetter = 0;
    const int trials = 300;
    for (int k = 0; k < trials; ++k) {
        const Plane plane = testing::tiltedPlane(yaw(rng), pitch(rng), dist(rng));
        Truth t = project(pair, plane);
        for (auto& c : t.cam) c += Eigen::Vector2d(noise(rng), noise(rng));
        const Quad3 tri = triangulateCorners(pair, t.cam, t.proj);
        const double e0 = testing::angleBetween(fitPlane(tri).n, plane.n);
        const double e1 = testing::angleBetween(recoverRegion(pair, t.cam, t.proj).plane.n, plane.n);
        const double e2 = testing::angleBetween(recoverRegion(pair, t.cam, t.proj, 100.0).plane.n, plane.n);
        errPerCorner += e0;
        errJoint += e1;
        errStrong += e2;
        if (e1 <= e0) ++jointBetter;
    }
    errPerCorner /= trials;
    errJoint /= trials;
    errStrong /= trials;
    RecordProperty("mean_normal_error_per_corner_deg", std::to_string(errPerCorner * 180 / M_PI));
    RecordProperty("mean_normal_error_joint_deg", std::to_string(errJoint * 180 / M_PI));
    std::printf("mean normal error: per-corner %.4f deg, joint (w=1) %.4f deg, joint (w=100) %.4f deg, "
                "joint better in %d/%d\n",
                errPerCorner * 180 / M_PI, errJoint * 180 / M_PI, errStrong * 180 / M_PI, jointBetter, trials);
    EXPECT_LT(errJoint, errPerCorner);
    EXPECT_LE(errStrong, errJoint * 1.05);
}

TEST(FitPlane, OrientedAwayFromCamera) {
    const std::vector<Eigen::Vector3d> pts{{-1, -1, 2}, {1, -1, 2}, {1, 1, 2}, {-1, 1, 2}, {0, 0, 2}};
    const Plane p = fitPlane(pts);
    EXPECT_LT((p.n - Eigen::Vector3d(0, 0, 1)).norm(), 1e-12);
    EXPECT_NEAR(p.d, 2.0, 1e-12);
    // The same points listed the other way round give the same plane.
    const std::vector<Eigen::Vector3d> rev(pts.rbegin(), pts.rend());
    const Plane q = fitPlane(rev);
    EXPECT_LT((q.n - p.n).norm(), 1e-12);
}

TEST(FitPlane, LeastSquaresOfNoisyPoints) {
    const Plane truth = testing::tiltedPlane(0.3, 0.2, 1.7);
    const Eigen::Vector3d a = truth.n.unitOrthogonal(), b = truth.n.cross(a);
    std::mt19937_64 rng(9);
    std::normal_distribution<double> off(0, 1e-3);
    std::uniform_real_distribution<double> u(-1, 1);
    std::vector<Eigen::Vector3d> pts;
    for (int i = 0; i < 400; ++i) pts.push_back(truth.n * truth.d + u(rng) * a + u(rng) * b + off(rng) * truth.n);
    const Plane p = fitPlane(pts);
    EXPECT_LT(testing::angleBetween(p.n, truth.n), 5e-4);
    EXPECT_NEAR(p.d, truth.d, 5e-4);
}

}  // namespace
}  // namespace keystone::vision
