// The valid display area against shapes whose best rectangle is known, and
// against the seed's centroid growth.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "vision/surface/display_area.hpp"

namespace keystone::vision::surface {
namespace {

std::vector<Eigen::Vector2d> polygon(std::initializer_list<Eigen::Vector2d> pts) { return pts; }

bool insidePolygon(const std::vector<Eigen::Vector2d>& poly, const cv::Rect2d& r, double tol = 1e-6) {
    std::vector<cv::Point2f> contour;
    for (const auto& p : poly) contour.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    for (int i = 0; i <= 100; ++i) {
        const double t = i / 100.0;
        for (const cv::Point2d p : {cv::Point2d(r.x + t * r.width, r.y), cv::Point2d(r.x + t * r.width, r.y + r.height),
                                    cv::Point2d(r.x, r.y + t * r.height), cv::Point2d(r.x + r.width, r.y + t * r.height)})
            if (cv::pointPolygonTest(contour, cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y)), true) < -tol)
                return false;
    }
    return true;
}

TEST(LargestAspectRect, InsideARectangle) {
    const auto poly = polygon({{10, 20}, {410, 20}, {410, 220}, {10, 220}});
    const cv::Rect2d r = largestAspectRect({poly}, 4.0 / 3.0);
    EXPECT_NEAR(r.width / r.height, 4.0 / 3.0, 1e-9);
    EXPECT_NEAR(r.height, 200, 1.5);
    EXPECT_TRUE(insidePolygon(poly, r));
}

TEST(LargestAspectRect, InsideARightTriangleMatchesTheClosedForm) {
    // Legs A along x and B along y from the right angle at (50, 300), y up
    // the screen: the best rectangle sits in the right angle with
    // w / A + h / B = 1, w = a h.
    const double A = 600, B = 250, a = 16.0 / 9.0;
    const auto poly = polygon({{50, 300}, {50 + A, 300}, {50, 300 - B}});
    const cv::Rect2d r = largestAspectRect({poly}, a);
    const double h = 1 / (a / A + 1 / B);
    EXPECT_NEAR(r.height, h, 1.5 / a + 0.5);
    EXPECT_GT(r.area(), 0.99 * a * h * h);
    EXPECT_TRUE(insidePolygon(poly, r, 0.01));
}

// The seed's rectangle: centred on the coverage's centroid, grown until it
// touches the boundary.
cv::Rect2d centroidGrowth(const std::vector<Eigen::Vector2d>& poly, double aspect) {
    std::vector<cv::Point2f> contour;
    for (const auto& p : poly) contour.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    const cv::Moments m = cv::moments(contour);
    const cv::Point2d c(m.m10 / m.m00, m.m01 / m.m00);
    double h = 0;
    while (insidePolygon(poly, cv::Rect2d(c.x - aspect * (h + 0.25) / 2, c.y - (h + 0.25) / 2, aspect * (h + 0.25), h + 0.25)))
        h += 0.25;
    return cv::Rect2d(c.x - aspect * h / 2, c.y - h / 2, aspect * h, h);
}

TEST(LargestAspectRect, BeatsCentroidGrowthOnAnAsymmetricCoverage) {
    // A keystoned, clipped coverage: far from symmetric about its centroid.
    const auto poly = polygon({{100, 100}, {900, 60}, {880, 700}, {300, 700}, {100, 400}});
    const double a = 4.0 / 3.0;
    const cv::Rect2d ours = largestAspectRect({poly}, a);
    const cv::Rect2d seed = centroidGrowth(poly, a);
    EXPECT_TRUE(insidePolygon(poly, ours, 0.01));
    EXPECT_GT(ours.area(), 1.05 * seed.area());
    std::printf("ours %.0f px^2, centroid growth %.0f px^2\n", ours.area(), seed.area());
    // Finer cells change it by no more than the bound (3 cells of width).
    const cv::Rect2d fine = largestAspectRect({poly}, a, 0.25);
    EXPECT_NEAR(ours.width, fine.width, 1.5);
}

TEST(LargestAspectRect, UnionOfTwoCoverages) {
    const auto left = polygon({{0, 0}, {300, 0}, {300, 300}, {0, 300}});
    const auto right = polygon({{250, 10}, {560, 10}, {560, 290}, {250, 290}});
    const cv::Rect2d alone = largestAspectRect({left}, 16.0 / 9.0);
    const cv::Rect2d both = largestAspectRect({left, right}, 16.0 / 9.0);
    EXPECT_GT(both.area(), 2.5 * alone.area());
    EXPECT_NEAR(both.height, 280, 2);
}

TEST(LargestAspectRect, NothingInsideGivesEmpty) {
    EXPECT_TRUE(largestAspectRect({}, 1.5).empty());
    EXPECT_TRUE(largestAspectRect({polygon({{0, 0}, {1, 0}, {0, 1}})}, -1).empty());
}

TEST(Similarity, FillsTheRectangleWithPixelCentres) {
    const Similarity s = Similarity::fill(cv::Rect2d(100, 50, 320, 180), {1280, 720});
    EXPECT_NEAR(s.toCamera({-0.5, -0.5}).x(), 100, 1e-12);
    EXPECT_NEAR(s.toCamera({1279.5, 719.5}).y(), 230, 1e-12);
    EXPECT_NEAR(s.toContent(s.toCamera({17, 33})).y(), 33, 1e-12);
}

}  // namespace
}  // namespace keystone::vision::surface
