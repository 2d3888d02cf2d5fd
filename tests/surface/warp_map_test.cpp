// The gates of the non-planar correction on the simulated rig, from noisy
// corner correspondences to the renderer's map: every projector pixel of the
// map lands, as the viewer camera sees it (ray casting), where its content
// pixel belongs in the target rectangle.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "tests/surface/fit_rig.hpp"
#include "vision/surface/display_area.hpp"
#include "vision/surface/mapping.hpp"
#include "vision/surface/warp_map.hpp"

namespace keystone::vision::surface {
namespace {

using testing::Shape;

const cv::Size kProjector(854, 480), kContent(1280, 720), kInner(28, 21);

struct Gate {
    double rmsPx = 0, interiorMaxPx = 0, aspectError = 0, areaRatio = 0;
    bool insideTruth = true;
    int pixels = 0;
};

Gate runGate(Shape shape, double noise) {
    const auto scene = testing::makeViewerScene(shape);
    const auto proj = testing::gridCorners(kProjector, kInner);
    const auto cam = testing::truthCamera(scene, proj, noise, 3);
    const SurfaceMapping m = fitSurfaceMapping(proj, cam, kInner);
    const double aspect = static_cast<double>(kContent.width) / kContent.height;
    const cv::Rect2d rect = largestAspectRect({cameraOutline(m)}, aspect);
    const WarpMap w = makeWarpMap(m, rect, kContent, kProjector);

    Gate g;
    g.aspectError = std::abs(rect.width / rect.height / aspect - 1);
    // The corner grid's outline as the viewer sees it, by ray casting.
    SurfaceMapping truth = m;
    truth.cameraCorners = testing::truthCamera(scene, proj);
    std::vector<Eigen::Vector2d> outline;
    const auto corner = [&](int c, int r) { return proj[static_cast<size_t>(r * kInner.width + c)]; };
    const Eigen::Vector2d quad[4] = {corner(0, 0), corner(kInner.width - 1, 0), corner(kInner.width - 1, kInner.height - 1),
                                     corner(0, kInner.height - 1)};
    for (int s = 0; s < 4; ++s)
        for (int i = 0; i < 200; ++i)
            outline.push_back(*scene.rig->projectorToCamera(quad[s] + (quad[(s + 1) % 4] - quad[s]) * (i / 200.0), scene.wall));
    const cv::Rect2d best = largestAspectRect({outline}, aspect, 0.25);
    g.areaRatio = rect.area() / best.area();
    std::vector<cv::Point2f> contour;
    for (const auto& p : outline) contour.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    for (int i = 0; i <= 50; ++i) {
        const double t = i / 50.0;
        for (const cv::Point2d p : {cv::Point2d(rect.x + t * rect.width, rect.y), cv::Point2d(rect.x + t * rect.width, rect.br().y),
                                    cv::Point2d(rect.x, rect.y + t * rect.height), cv::Point2d(rect.br().x, rect.y + t * rect.height)})
            if (cv::pointPolygonTest(contour, cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y)), true) < -0.5)
                g.insideTruth = false;
    }

    const Similarity S = Similarity::fill(rect, kContent);
    const cv::Rect2d interior(rect.x + 0.02 * rect.width, rect.y + 0.02 * rect.height, 0.96 * rect.width, 0.96 * rect.height);
    double sum = 0;
    for (int y = 0; y < kProjector.height; y += 3)
        for (int x = 0; x < kProjector.width; x += 3) {
            const float qx = w.mapX.at<float>(y, x), qy = w.mapY.at<float>(y, x);
            if (qx < 0 || qy < 0) continue;
            const Eigen::Vector2d seen = *scene.rig->projectorToCamera(Eigen::Vector2d(x, y), scene.wall);
            const Eigen::Vector2d belongs = S.toCamera(Eigen::Vector2d(qx, qy));
            const double e = (seen - belongs).norm();
            sum += e * e;
            ++g.pixels;
            if (interior.contains(cv::Point2d(belongs.x(), belongs.y()))) g.interiorMaxPx = std::max(g.interiorMaxPx, e);
        }
    g.rmsPx = std::sqrt(sum / std::max(g.pixels, 1));
    return g;
}

void expectGates(const Gate& g) {
    EXPECT_GT(g.pixels, 5000);
    EXPECT_LT(g.rmsPx, 0.5);
    EXPECT_LT(g.interiorMaxPx, 1.0);
    EXPECT_LT(g.aspectError, 0.005);
    EXPECT_GT(g.areaRatio, 0.9);
    EXPECT_TRUE(g.insideTruth);
}

TEST(SurfaceGates, ConcaveCylinder) {
    const Gate g = runGate(Shape::Cylinder, 0.1);
    expectGates(g);
    std::printf("cylinder: rms %.3f px, interior max %.3f px, area %.3f of the best\n", g.rmsPx, g.interiorMaxPx, g.areaRatio);
}

TEST(SurfaceGates, CurtainWaves) {
    const Gate g = runGate(Shape::Curtain, 0.1);
    expectGates(g);
    std::printf("curtain: rms %.3f px, interior max %.3f px, area %.3f of the best\n", g.rmsPx, g.interiorMaxPx, g.areaRatio);
}

TEST(WarpMap, NothingShownOutsideTheRectangleAndTheGrid) {
    const auto scene = testing::makeViewerScene(Shape::Plane);
    const auto proj = testing::gridCorners(kProjector, {9, 6});
    const SurfaceMapping m = fitSurfaceMapping(proj, testing::truthCamera(scene, proj), {9, 6});
    const cv::Rect2d rect = largestAspectRect({cameraOutline(m)}, 16.0 / 9.0);
    const WarpMap w = makeWarpMap(m, rect, kContent, kProjector);
    ASSERT_EQ(w.mapX.size(), kProjector);
    ASSERT_EQ(w.mapX.type(), CV_32FC1);
    EXPECT_LT(w.mapX.at<float>(0, 0), 0);  // the margin outside the grid
    EXPECT_LT(w.mapY.at<float>(kProjector.height - 1, kProjector.width - 1), 0);
    double lo, hi;
    cv::minMaxLoc(w.mapX, &lo, &hi);
    EXPECT_LE(hi, kContent.width - 1);
    EXPECT_GT(hi, kContent.width - 3);  // the content reaches the rectangle's edge
    EXPECT_GT(cv::countNonZero(w.mapX >= 0), kProjector.area() / 3);
}

TEST(WarpMap, SerialisesAndRejectsCorruptFiles) {
    WarpMap w;
    w.mapX = cv::Mat(4, 6, CV_32F, cv::Scalar(1.5f));
    w.mapY = cv::Mat(4, 6, CV_32F, cv::Scalar(-1.0f));
    w.targetRect = cv::Rect2d(10, 20, 160, 90);
    w.content = {1280, 720};
    const std::string text = serializeWarpMap(w, 0.12, 0.2);
    const WarpMap back = parseWarpMap(text, "map.yml");
    EXPECT_EQ(cv::norm(back.mapX, w.mapX, cv::NORM_INF), 0);
    EXPECT_EQ(back.targetRect, w.targetRect);
    EXPECT_EQ(back.content, w.content);
    try {
        parseWarpMap("%YAML:1.0\n---\nmap_x: 3\n", "bad.yml");
        FAIL();
    } catch (const std::runtime_error& e) {
        EXPECT_NE(std::string(e.what()).find("bad.yml: map_x"), std::string::npos) << e.what();
    }
    EXPECT_THROW(parseWarpMap("garbage {{", "bad.yml"), std::runtime_error);
    WarpMap odd = w;
    odd.mapY = cv::Mat(3, 6, CV_32F, cv::Scalar(0.0f));
    EXPECT_THROW(parseWarpMap(serializeWarpMap(odd, 0, 0), "odd.yml"), std::runtime_error);
}

}  // namespace
}  // namespace keystone::vision::surface
