#include <gtest/gtest.h>

#include <chrono>
#include <random>

#include "tests/vision/test_rig.hpp"
#include "vision/homography.hpp"
#include "vision/rectangle.hpp"

namespace keystone::vision {
namespace {

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

// Signed distance of p inside the convex quad (positive inside), any winding.
double insideMargin(const Quad2& q, const Eigen::Vector2d& p) {
    double area = 0;
    for (size_t i = 0; i < 4; ++i) area += cross2(q[i], q[(i + 1) % 4]);
    const double sign = area > 0 ? 1 : -1;
    double m = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < 4; ++i) {
        const Eigen::Vector2d e = q[(i + 1) % 4] - q[i];
        m = std::min(m, sign * cross2(e, p - q[i]) / e.norm());
    }
    return m;
}

double rectMargin(const Quad2& q, const Quad2& r) {
    double m = std::numeric_limits<double>::infinity();
    for (const auto& c : r) m = std::min(m, insideMargin(q, c));
    return m;
}

void expectUprightRect(const Quad2& r, double aspect) {
    EXPECT_DOUBLE_EQ(r[0].y(), r[1].y());
    EXPECT_DOUBLE_EQ(r[2].y(), r[3].y());
    EXPECT_DOUBLE_EQ(r[0].x(), r[3].x());
    EXPECT_DOUBLE_EQ(r[1].x(), r[2].x());
    const double w = r[1].x() - r[0].x(), h = r[3].y() - r[0].y();
    EXPECT_GT(w, 0);
    EXPECT_GT(h, 0);
    EXPECT_NEAR(w / h, aspect, 1e-12 * aspect);
}

TEST(LargestInscribedRectangle, SquareWithAspectOneIsTheSquare) {
    const Quad2 sq{Eigen::Vector2d(1, 2), Eigen::Vector2d(4, 2), Eigen::Vector2d(4, 5), Eigen::Vector2d(1, 5)};
    const auto r = largestInscribedRectangle(sq, 1.0);
    ASSERT_TRUE(r);
    for (size_t i = 0; i < 4; ++i) EXPECT_LT(((*r)[i] - sq[i]).norm(), 1e-12);
}

TEST(LargestInscribedRectangle, WideRectangleInSquareIsCentred) {
    const Quad2 sq{Eigen::Vector2d(0, 0), Eigen::Vector2d(2, 0), Eigen::Vector2d(2, 2), Eigen::Vector2d(0, 2)};
    const auto r = largestInscribedRectangle(sq, 2.0);
    ASSERT_TRUE(r);
    expectUprightRect(*r, 2.0);
    EXPECT_NEAR((*r)[0].x(), 0, 1e-12);
    EXPECT_NEAR((*r)[1].x(), 2, 1e-12);
    // Free to slide vertically: centred in its room.
    EXPECT_NEAR((*r)[0].y(), 0.5, 1e-12);
    EXPECT_NEAR((*r)[3].y(), 1.5, 1e-12);
}

// Trapezoid narrow at the top: top edge |u| <= 1 at v = 0, bottom |u| <= 2
// at v = 2, sides |u| <= 1 + v / 2. For aspect a >= 1 the top corners touch
// the sides and the bottom touches the bottom edge:
//   a s / 2 = 1 + v0 / 2 and v0 + s = 2  =>  s = 4 / (a + 1), v0 = 2 (a - 1) / (a + 1).
// For a < 1 the height fills the trapezoid: s = 2, v0 = 0, centred at u = 0.
TEST(LargestInscribedRectangle, TrapezoidClosedForm) {
    const Quad2 trap{Eigen::Vector2d(-1, 0), Eigen::Vector2d(1, 0), Eigen::Vector2d(2, 2), Eigen::Vector2d(-2, 2)};
    for (double a : {1.0, 1.5, 2.0, 16.0 / 9.0, 3.0}) {
        const auto r = largestInscribedRectangle(trap, a);
        ASSERT_TRUE(r);
        expectUprightRect(*r, a);
        const double s = 4 / (a + 1), v0 = 2 * (a - 1) / (a + 1);
        EXPECT_NEAR((*r)[3].y() - (*r)[0].y(), s, 1e-12) << a;
        EXPECT_NEAR((*r)[0].y(), v0, 1e-12) << a;
        EXPECT_NEAR((*r)[0].x() + (*r)[1].x(), 0, 1e-12) << a;
    }
    const auto r = largestInscribedRectangle(trap, 0.5);
    ASSERT_TRUE(r);
    EXPECT_NEAR((*r)[3].y() - (*r)[0].y(), 2, 1e-12);
    EXPECT_NEAR((*r)[0].y(), 0, 1e-12);
    EXPECT_NEAR((*r)[0].x() + (*r)[1].x(), 0, 1e-12);
}

// Brute force: for each centre on a grid, the largest feasible height by
// bisection (feasibility is monotone in s for a fixed centre); then the grid
// is refined around the best centre (the best height is concave in the
// centre: the feasible set is convex in (u, v, s)).
double bruteForceArea(const Quad2& q, double aspect, int grid) {
    Eigen::Vector2d lo = q[0], hi = q[0];
    for (const auto& p : q) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
    const auto bestHeight = [&](const Eigen::Vector2d& c) {
        if (insideMargin(q, c) <= 0) return 0.0;
        double a = 0, b = (hi - lo).norm();
        for (int it = 0; it < 50; ++it) {
            const double s = (a + b) / 2, hw = aspect * s / 2, hh = s / 2;
            const Quad2 r{c + Eigen::Vector2d(-hw, -hh), c + Eigen::Vector2d(hw, -hh), c + Eigen::Vector2d(hw, hh),
                          c + Eigen::Vector2d(-hw, hh)};
            (rectMargin(q, r) >= 0 ? a : b) = s;
        }
        return a;
    };
    double best = 0;
    Eigen::Vector2d bestCentre = (lo + hi) / 2;
    Eigen::Vector2d half = (hi - lo) / 2;
    for (int level = 0; level < 8; ++level) {
        const Eigen::Vector2d base = bestCentre - half;
        for (int i = 0; i <= grid; ++i)
            for (int j = 0; j <= grid; ++j) {
                const Eigen::Vector2d c = base + Eigen::Vector2d(2 * half.x() * i / grid, 2 * half.y() * j / grid);
                const double s = bestHeight(c);
                if (s > best) {
                    best = s;
                    bestCentre = c;
                }
            }
        half *= 8.0 / grid;
    }
    return aspect * best * best;
}

TEST(LargestInscribedRectangle, RandomConvexQuadsAgainstBruteForce) {
    std::mt19937_64 rng(77);
    std::uniform_real_distribution<double> jitter(-0.35, 0.35), aspectDist(0.5, 2.5);
    int tested = 0;
    double worstRatio = 0;
    while (tested < 25) {
        // A perturbed square, kept only when convex.
        Quad2 q{Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0), Eigen::Vector2d(1, 1), Eigen::Vector2d(0, 1)};
        for (auto& p : q) p += Eigen::Vector2d(jitter(rng), jitter(rng));
        const double a = aspectDist(rng);
        const auto r = largestInscribedRectangle(q, a);
        bool convex = true;
        for (size_t i = 0; i < 4; ++i)
            convex = convex && cross2(q[(i + 1) % 4] - q[i], q[(i + 2) % 4] - q[(i + 1) % 4]) > 1e-3;
        if (!convex) continue;
        ++tested;
        ASSERT_TRUE(r);
        expectUprightRect(*r, a);
        const double margin = rectMargin(q, *r);
        EXPECT_GT(margin, -1e-12);  // inside
        EXPECT_LT(margin, 1e-12);   // and touching
        const double area = ((*r)[1].x() - (*r)[0].x()) * ((*r)[3].y() - (*r)[0].y());
        const double brute = bruteForceArea(q, a, 40);
        EXPECT_GE(area, brute * (1 - 1e-9));
        EXPECT_LE(area, brute * 1.01);
        worstRatio = std::max(worstRatio, area / brute);
        // The other winding gives the same rectangle.
        const Quad2 rev{q[3], q[2], q[1], q[0]};
        const auto r2 = largestInscribedRectangle(rev, a);
        ASSERT_TRUE(r2);
        for (size_t i = 0; i < 4; ++i) EXPECT_LT(((*r2)[i] - (*r)[i]).norm(), 1e-9);
    }
    std::printf("LP area / brute-force area: at most %.6f\n", worstRatio);
}

TEST(LargestInscribedRectangle, RejectsNonConvexAndDegenerate) {
    const Quad2 dart{Eigen::Vector2d(0, 0), Eigen::Vector2d(2, 0), Eigen::Vector2d(0.5, 0.5), Eigen::Vector2d(0, 2)};
    EXPECT_FALSE(largestInscribedRectangle(dart, 1.0));
    const Quad2 bowtie{Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1), Eigen::Vector2d(1, 0), Eigen::Vector2d(0, 1)};
    EXPECT_FALSE(largestInscribedRectangle(bowtie, 1.0));
    const Quad2 line{Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0), Eigen::Vector2d(2, 0), Eigen::Vector2d(3, 0)};
    EXPECT_FALSE(largestInscribedRectangle(line, 1.0));
    // Eigen's vectors are not zeroed by value-initialisation: spelled out.
    const Quad2 point{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
    EXPECT_FALSE(largestInscribedRectangle(point, 1.0));
    const Quad2 sq{Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0), Eigen::Vector2d(1, 1), Eigen::Vector2d(0, 1)};
    EXPECT_FALSE(largestInscribedRectangle(sq, 0.0));
    EXPECT_FALSE(largestInscribedRectangle(sq, std::nan("")));
}

TEST(PlaneFrame, FrontalAndTilted) {
    Plane frontal;
    frontal.n = Eigen::Vector3d::UnitZ();
    frontal.d = 2;
    const PlaneFrame f = PlaneFrame::upright(frontal);
    EXPECT_LT((f.right - Eigen::Vector3d::UnitX()).norm(), 1e-15);
    EXPECT_LT((f.down - Eigen::Vector3d::UnitY()).norm(), 1e-15);
    EXPECT_LT((f.origin - Eigen::Vector3d(0, 0, 2)).norm(), 1e-15);

    const Plane tilted = testing::tiltedPlane(0.5, -0.3, 1.5);
    const PlaneFrame g = PlaneFrame::upright(tilted);
    EXPECT_NEAR(g.right.norm(), 1, 1e-12);
    EXPECT_NEAR(g.down.norm(), 1, 1e-12);
    EXPECT_NEAR(g.right.dot(tilted.n), 0, 1e-12);
    EXPECT_NEAR(g.down.dot(tilted.n), 0, 1e-12);
    EXPECT_NEAR(g.right.dot(g.down), 0, 1e-12);
    EXPECT_GT(g.down.y(), 0);
    EXPECT_GT(g.right.x(), 0);
    // right is the camera x axis projected: no component along the plane's
    // other in-plane axis other than what x itself has.
    EXPECT_NEAR(g.down.dot(Eigen::Vector3d::UnitX()), 0, 1e-12);
    EXPECT_NEAR(tilted.n.dot(g.origin), tilted.d, 1e-12);
    const Eigen::Vector2d uv(0.3, -0.7);
    EXPECT_LT((g.toPlane(g.toCamera(uv)) - uv).norm(), 1e-12);
}

void checkCorrection(const ProCamPair& pair, const Plane& plane, int cw, int ch, double margin) {
    const auto c = computeCorrection(pair, plane, cw, ch, margin);
    ASSERT_TRUE(c);
    const PlaneFrame frame = PlaneFrame::upright(plane);
    for (size_t i = 0; i < 4; ++i) {
        const Eigen::Vector3d& X = c->wallRect[i];
        EXPECT_NEAR(plane.n.dot(X), plane.d, 1e-12);
        const Eigen::Vector3d a = c->wallRect[(i + 1) % 4] - X, b = c->wallRect[(i + 3) % 4] - X;
        EXPECT_NEAR(a.dot(b) / (a.norm() * b.norm()), 0, 1e-9) << "corner " << i;
        EXPECT_LT((pair.projectToProjector(X) - c->projRect[i]).norm(), 1e-9);
        // Inside the usable projector area.
        EXPECT_GE(c->projRect[i].x(), -0.5 + margin - 1e-6);
        EXPECT_LE(c->projRect[i].x(), pair.projector.width - 0.5 - margin + 1e-6);
        EXPECT_GE(c->projRect[i].y(), -0.5 + margin - 1e-6);
        EXPECT_LE(c->projRect[i].y(), pair.projector.height - 0.5 - margin + 1e-6);
    }
    const Eigen::Vector3d top = c->wallRect[1] - c->wallRect[0], side = c->wallRect[3] - c->wallRect[0];
    EXPECT_NEAR(top.norm() / side.norm(), static_cast<double>(cw) / ch, 1e-12);
    EXPECT_NEAR(top.dot(frame.down), 0, 1e-12);  // upright: the top edge is horizontal
    EXPECT_GT(top.dot(frame.right), 0);          // TL to TR runs right
    EXPECT_GT(side.dot(frame.down), 0);          // TL to BL runs down
    EXPECT_NEAR(c->area, top.norm() * side.norm(), 1e-12);
    // The pre-warp takes the content's outer corners to projRect.
    const Quad2 content{Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(cw - 0.5, -0.5), Eigen::Vector2d(cw - 0.5, ch - 0.5),
                        Eigen::Vector2d(-0.5, ch - 0.5)};
    for (size_t i = 0; i < 4; ++i) EXPECT_LT((applyHomography(c->prewarp, content[i]) - c->projRect[i]).norm(), 1e-8);
    EXPECT_NEAR(c->prewarp(2, 2), 1.0, 1e-12);
    // The same as the general DLT of those four correspondences.
    const Eigen::Matrix3d H = homographyDLT(content, c->projRect);
    EXPECT_LT((H - c->prewarp).cwiseAbs().maxCoeff() / H.norm(), 1e-9);
}

TEST(ComputeCorrection, FrontalPlane) {
    const ProCamPair pair = testing::makePair();
    Plane plane;
    plane.d = 2;
    checkCorrection(pair, plane, 1280, 720, 12);
    const auto c = computeCorrection(pair, plane, 1280, 720, 12);
    ASSERT_TRUE(c);
    // Nearly frontal: the rectangle fills most of the projector's width and
    // sits about in the middle of the projector image.
    const Eigen::Vector2d centre = (c->projRect[0] + c->projRect[2]) / 2;
    EXPECT_NEAR(centre.x(), 427, 0.05 * 854);
    EXPECT_NEAR(centre.y(), 240, 0.05 * 480);
    EXPECT_GT(c->projRect[1].x() - c->projRect[0].x(), 0.85 * (854 - 24));
}

TEST(ComputeCorrection, TiltedPlanes) {
    const ProCamPair pair = testing::makePair();
    for (const Plane& plane : {testing::tiltedPlane(0.5, 0, 1.5), testing::tiltedPlane(-0.4, 0.3, 2.2),
                               testing::tiltedPlane(0.2, -0.45, 1.1)}) {
        checkCorrection(pair, plane, 1280, 720, 12);
        checkCorrection(pair, plane, 640, 640, 0);
    }
}

TEST(ComputeCorrection, PlaneBehindProjectorGivesNothing) {
    const ProCamPair pair = testing::makePair();
    Plane behind;
    behind.n = Eigen::Vector3d(0, 0, -1);
    behind.d = 1;
    EXPECT_FALSE(computeCorrection(pair, behind, 1280, 720, 12));
    // Edge-on enough that the projector's top corner rays miss in front.
    EXPECT_FALSE(computeCorrection(pair, testing::tiltedPlane(0, -1.45, 1.0), 1280, 720, 12));
}

TEST(ComputeCorrection, FastEnoughForEveryFrame) {
    const ProCamPair pair = testing::makePair();
    const Plane plane = testing::tiltedPlane(0.3, -0.2, 1.8);
    const int n = 20000;
    double sink = 0;
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < n; ++i) {
        Plane p = plane;
        p.d += 1e-6 * i;
        sink += computeCorrection(pair, p, 1280, 720, 12)->area;
    }
    const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / n;
    std::printf("computeCorrection: %.2f us per call (area sum %.3f)\n", us, sink);
    EXPECT_LT(us, 1000.0);  // generous: also holds in sanitizer builds
}

}  // namespace
}  // namespace keystone::vision
