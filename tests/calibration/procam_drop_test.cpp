// The crosses' solve (vision/procam_solve.hpp) on views made from the
// simulated rig's truth with a little noise: a view whose card corner was
// misplaced (what a card reaching out of the projected light gives) is
// dropped, the pair meets the gates without it, and with dropping off it
// is kept.
#include <gtest/gtest.h>

#include <random>

#include "sim/card_session.hpp"
#include "sim/procam_board_session.hpp"
#include "sim/rig.hpp"
#include "vision/procam_solve.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

std::vector<kv::ProCamView> syntheticViews(const kv::ProCamPair& pair, const ks::CardSession& session,
                                           const kv::CrossGrid& grid, size_t count) {
    std::mt19937_64 rng(11);
    std::normal_distribution<double> noise(0, 0.03);
    const double w = session.cardSize.x() / 2, h = session.cardSize.y() / 2;
    std::vector<kv::ProCamView> views;
    for (size_t i = 0; i < count; ++i) {
        const ks::Pose card = ks::cardInCamera(session, pair, i);
        kv::ProCamView v;
        const Eigen::Vector3d corners[4] = {{-w, -h, 0}, {w, -h, 0}, {w, h, 0}, {-w, h, 0}};
        for (size_t k = 0; k < 4; ++k)
            v.corners[k] = pair.camera.project(card.toCamera(corners[k])) + Eigen::Vector2d(noise(rng), noise(rng));
        kv::Plane plane;
        plane.n = card.R.col(2);
        plane.d = plane.n.dot(card.t);
        if (plane.d < 0) {
            plane.n = -plane.n;
            plane.d = -plane.d;
        }
        for (int c = 0; c < grid.count(); ++c) {
            Eigen::Vector3d X;
            if (!pair.castProjectorRay(grid.centre(c), plane, &X)) continue;
            const Eigen::Vector3d inCard = card.R.transpose() * (X - card.t);
            if (std::abs(inCard.x()) > w - 0.02 || std::abs(inCard.y()) > h - 0.02) continue;
            v.crosses.push_back({c, pair.camera.project(X) + Eigen::Vector2d(noise(rng), noise(rng))});
        }
        views.push_back(v);
    }
    return views;
}

TEST(ProCamSolve, DropsAViewThatFitsFarWorseThanTheOthers) {
    const kv::ProCamPair truth = ks::defaultPair(640, 480);
    const ks::CardSession session = ks::defaultCardSession();
    const kv::CrossGrid grid;
    std::vector<kv::ProCamView> views = syntheticViews(truth, session, grid, 10);
    // View 6's bottom-right corner 4 px off: the lit outline cut by the
    // picture's edge.
    views[6].corners[2] += Eigen::Vector2d(-4.0, -3.0);
    std::string why;
    const auto s = kv::solveProCam(truth.camera, grid, session.cardSize, views, {}, &why);
    ASSERT_TRUE(s) << why;
    ASSERT_EQ(s->droppedViews, std::vector<int>{6});
    EXPECT_EQ(s->views, 9);
    for (const int i : s->viewIndex) EXPECT_NE(i, 6);
    const ks::PairError e = ks::pairError(truth, s->pair);
    EXPECT_LE(e.backProjectionMeanPx, 0.3);
    EXPECT_LE(e.rotationDeg, 0.1);
    EXPECT_LE(e.translationMm, 2.0);

    kv::ProCamSolveOptions keepAll;
    keepAll.dropViewFactor = 0;
    const auto all = kv::solveProCam(truth.camera, grid, session.cardSize, views, keepAll, &why);
    ASSERT_TRUE(all) << why;
    EXPECT_TRUE(all->droppedViews.empty());
    EXPECT_EQ(all->views, 10);
}

}  // namespace
