// Two projectors on a concave screen seen by one viewer camera: one display
// rectangle over the union, gamma-correct blend masks, and the luminance the
// viewer sees across the overlap.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "tests/surface/fit_rig.hpp"
#include "vision/surface/blend.hpp"
#include "vision/surface/display_area.hpp"
#include "vision/surface/warp_map.hpp"

namespace keystone::vision::surface {
namespace {

using testing::Shape;

const cv::Size kProjector(854, 480), kInner(19, 13), kContent(1920, 720);

// What the renderer does (gl/renderer.hpp): bilinear remap, black where the
// map is negative, times the 8-bit blend mask.
cv::Mat renderProjector(const cv::Mat& content, const WarpMap& w, const cv::Mat& mask) {
    cv::Mat out;
    cv::remap(content, out, w.mapX, w.mapY, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    out.setTo(cv::Scalar::all(0), w.mapX < 0);
    if (!mask.empty()) {
        cv::Mat m8, m3;
        mask.convertTo(m8, CV_8U, 255.0);
        cv::merge(std::vector<cv::Mat>{m8, m8, m8}, m3);
        cv::multiply(out, m3, out, 1.0 / 255);
    }
    return out;
}

struct Profile {
    double worstStep = 0;  // max |L / median - 1| over the rectangle's columns
    double overlapColumns = 0;
};

Profile luminanceAcross(bool blend) {
    // Half-size camera (512x384) with a wide lens, projectors 1.1 m apart.
    const auto left = testing::makeViewerScene(Shape::Cylinder, {-0.55, 0.2, 0.1}, 0.5, -0.55, 560, 4.0);
    const auto right = testing::makeViewerScene(Shape::Cylinder, {0.55, 0.2, 0.1}, 0.5, 0.55, 560, 4.0);
    const cv::Size camera(left.rig->pair().camera.width, left.rig->pair().camera.height);
    const auto proj = testing::gridCorners(kProjector, kInner);
    std::vector<SurfaceMapping> mappings;
    for (const auto* s : {&left, &right})
        mappings.push_back(fitSurfaceMapping(proj, testing::truthCamera(*s, proj, 0.1, 5), kInner));
    const auto outlines = coverageOutlines(mappings);
    const cv::Rect2d rect = largestAspectRect(outlines, static_cast<double>(kContent.width) / kContent.height);
    EXPECT_GT(rect.width, 1.3 * largestAspectRect({outlines[0]}, 1.0 * kContent.width / kContent.height).width);
    const auto masks = makeBlendMasks(mappings, {kProjector, kProjector}, camera);

    const cv::Mat content(kContent, CV_8UC3, cv::Scalar::all(150));
    cv::Mat light = cv::Mat::zeros(camera, CV_32F);
    const double gamma = left.rig->optics().gamma;
    cv::Mat coveredBoth = cv::Mat::ones(camera, CV_8U);
    for (size_t i = 0; i < 2; ++i) {
        const auto& scene = i == 0 ? left : right;
        const WarpMap w = makeWarpMap(mappings[i], rect, kContent, kProjector);
        const cv::Mat seen = scene.rig->render(renderProjector(content, w, blend ? masks[i] : cv::Mat()), scene.wall, 1);
        cv::Mat grey, lin;
        cv::cvtColor(seen, grey, cv::COLOR_BGR2GRAY);
        grey.convertTo(lin, CV_32F, 1.0 / 255);
        cv::pow(lin, gamma, lin);
        light += lin;
        cv::Mat cov = cv::Mat::zeros(camera, CV_8U);
        std::vector<cv::Point> pts;
        for (const auto& p : outlines[i]) pts.emplace_back(static_cast<int>(p.x()), static_cast<int>(p.y()));
        cv::fillPoly(cov, std::vector<std::vector<cv::Point>>{pts}, 1);
        coveredBoth &= cov;
    }
    // Column profile (median over the rows) inside the rectangle, 3% in.
    const int x0 = static_cast<int>(std::ceil(rect.x + 0.03 * rect.width)), x1 = static_cast<int>(rect.br().x - 0.03 * rect.width);
    const int y0 = static_cast<int>(std::ceil(rect.y + 0.05 * rect.height)), y1 = static_cast<int>(rect.br().y - 0.05 * rect.height);
    std::vector<double> columns;
    Profile p;
    for (int x = x0; x <= x1; ++x) {
        std::vector<float> v;
        for (int y = y0; y <= y1; ++y) v.push_back(light.at<float>(y, x));
        std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
        columns.push_back(v[v.size() / 2]);
        if (coveredBoth.at<uint8_t>((y0 + y1) / 2, x)) ++p.overlapColumns;
    }
    std::vector<double> sorted = columns;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
    const double median = sorted[sorted.size() / 2];
    for (double c : columns) p.worstStep = std::max(p.worstStep, std::abs(c / median - 1));
    return p;
}

TEST(SurfaceBlend, LuminanceEvenAcrossTheOverlap) {
    const Profile blended = luminanceAcross(true);
    EXPECT_GT(blended.overlapColumns, 40);
    EXPECT_LT(blended.worstStep, 0.02);
    std::printf("blended: worst luminance step %.4f over %d overlap columns\n", blended.worstStep,
                static_cast<int>(blended.overlapColumns));
    // Without the masks the overlap is twice as bright: the test can fail.
    const Profile raw = luminanceAcross(false);
    EXPECT_GT(raw.worstStep, 0.5);
    std::printf("unblended: worst luminance step %.4f\n", raw.worstStep);
}

}  // namespace
}  // namespace keystone::vision::surface
