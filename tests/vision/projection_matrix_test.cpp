#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>
#include <vector>

#include "tests/vision/test_rig.hpp"
#include "vision/projection_matrix.hpp"

namespace keystone::vision {
namespace {

// 3D points in front of the camera and the projector on a few planes (the
// calibration card at several poses), and their projector pixels.
struct Correspondences {
    std::vector<Eigen::Vector3d> X;
    std::vector<Eigen::Vector2d> x;
};

Correspondences synthetic(const ProCamPair& pair, double noisePx, uint64_t seed, int perPlane = 30) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> px(40, 814), py(30, 450);
    std::normal_distribution<double> noise(0, noisePx);
    Correspondences c;
    const Plane planes[] = {testing::tiltedPlane(0.4, 0.1, 1.0), testing::tiltedPlane(-0.3, 0.3, 1.4),
                            testing::tiltedPlane(0.1, -0.35, 0.8), testing::tiltedPlane(0.0, 0.0, 1.9)};
    for (const Plane& plane : planes)
        for (int i = 0; i < perPlane; ++i) {
            const Eigen::Vector2d xp(px(rng), py(rng));
            Eigen::Vector3d X;
            if (!pair.castProjectorRay(xp, plane, &X)) continue;
            c.X.push_back(X);
            c.x.push_back(xp + Eigen::Vector2d(noise(rng), noise(rng)));
        }
    return c;
}

TEST(ProjectionMatrix, NoiseFreeRecoversKRt) {
    const ProCamPair pair = testing::makePair();
    const Correspondences c = synthetic(pair, 0, 1);
    const Eigen::Matrix<double, 3, 4> G = estimateProjectionMatrix(c.X, c.x);
    EXPECT_LT(reprojectionRms(G, c.X, c.x), 1e-9);
    const ProjectionDecomposition dec = decomposeProjectionMatrix(G);
    EXPECT_LT((dec.K - pair.projector.K).cwiseAbs().maxCoeff(), 1e-9 * pair.projector.K.norm());
    EXPECT_LT((dec.R - pair.R).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((dec.t - pair.t).cwiseAbs().maxCoeff(), 1e-9);
    // Scaling of the returned G: |g3(0:3)| = 1 and it equals Kp [R | t].
    EXPECT_NEAR((G.topLeftCorner<3, 3>().row(2).norm()), 1.0, 1e-12);
    EXPECT_LT((G - pair.G()).cwiseAbs().maxCoeff(), 1e-9 * pair.G().norm());
}

TEST(ProjectionMatrix, MinimalSixPointsNoiseFree) {
    const ProCamPair pair = testing::makePair();
    // Six points in general position (not coplanar: from three planes).
    const Correspondences all = synthetic(pair, 0, 2, 2);
    Correspondences c;
    for (size_t i = 0; i < 6; ++i) {
        c.X.push_back(all.X[i]);
        c.x.push_back(all.x[i]);
    }
    const Eigen::Matrix<double, 3, 4> G = estimateProjectionMatrix(c.X, c.x);
    EXPECT_LT((G - pair.G()).cwiseAbs().maxCoeff(), 1e-7 * pair.G().norm());
}

TEST(ProjectionMatrix, NoisyReprojectionNearNoiseLevel) {
    const ProCamPair pair = testing::makePair();
    const double sigma = 0.5;
    const Correspondences c = synthetic(pair, sigma, 5, 100);
    const Eigen::Matrix<double, 3, 4> G = estimateProjectionMatrix(c.X, c.x);
    const double rms = reprojectionRms(G, c.X, c.x);
    // The residual of a least-squares fit of 11 parameters to 2n numbers:
    // sigma sqrt(1 - 11 / 2n) per coordinate, times sqrt(2) per point.
    const double expected = sigma * std::sqrt(2.0 * (1.0 - 11.0 / (2.0 * static_cast<double>(c.X.size()))));
    EXPECT_NEAR(rms, expected, 0.1 * expected);
    // The truth's error over the same points is the noise itself; the fit
    // cannot be worse than it.
    EXPECT_LE(rms, reprojectionRms(pair.G(), c.X, c.x) + 1e-12);
    // And the recovered projector stays close.
    const ProjectionDecomposition dec = decomposeProjectionMatrix(G);
    EXPECT_NEAR(dec.K(0, 0), pair.projector.K(0, 0), 0.02 * pair.projector.K(0, 0));
    EXPECT_LT(testing::angleBetween(dec.R.col(2), pair.R.col(2)), 0.01);
}

TEST(ProjectionMatrix, DecomposesKnownMatrixUpToScaleAndSign) {
    Eigen::Matrix3d K;
    K << 900.0, 1.5, 400.0, 0.0, 880.0, 300.0, 0.0, 0.0, 1.0;
    const Eigen::Matrix3d R = testing::rotation(0.3, -0.5, 0.9);
    const Eigen::Vector3d t(0.1, -0.2, 0.35);
    Eigen::Matrix<double, 3, 4> Rt;
    Rt << R, t;
    for (double scale : {1.0, 3.7e-3, -42.0}) {
        const Eigen::Matrix<double, 3, 4> G = scale * K * Rt;
        const ProjectionDecomposition dec = decomposeProjectionMatrix(G);
        EXPECT_LT((dec.K - K).cwiseAbs().maxCoeff(), 1e-9) << "scale " << scale;
        EXPECT_LT((dec.R - R).cwiseAbs().maxCoeff(), 1e-12) << "scale " << scale;
        EXPECT_LT((dec.t - t).cwiseAbs().maxCoeff(), 1e-12) << "scale " << scale;
        EXPECT_NEAR(dec.R.determinant(), 1.0, 1e-12);
        EXPECT_EQ(dec.K(1, 0), 0);
        EXPECT_EQ(dec.K(2, 0), 0);
        EXPECT_EQ(dec.K(2, 1), 0);
        EXPECT_GT(dec.K(0, 0), 0);
        EXPECT_GT(dec.K(1, 1), 0);
    }
}

TEST(ProjectionMatrix, RejectsTooFewPoints) {
    const std::vector<Eigen::Vector3d> X(5, Eigen::Vector3d(0, 0, 1));
    const std::vector<Eigen::Vector2d> x(5, Eigen::Vector2d(0, 0));
    EXPECT_THROW(estimateProjectionMatrix(X, x), std::invalid_argument);
}

}  // namespace
}  // namespace keystone::vision
