// The gates on rendered captures: the checkerboard projected onto the hard
// simulated surfaces, photographed by the 1024x768 viewer camera, detected,
// fitted, and the resulting map checked pixel by pixel against the
// simulator's truth of where the camera sees each projector pixel.
#include <gtest/gtest.h>

#include <cmath>

#include "sim/checkerboard_cases.hpp"
#include "vision/surface/checkerboard.hpp"
#include "vision/surface/surface_fit.hpp"

namespace keystone::vision::surface {
namespace {

void expectGates(const std::string& name, cv::Size inner) {
    const sim::CheckerboardCase c = sim::checkerboardHardCase(name);
    const sim::CheckerboardCapture capture(c.scene);
    const cv::Size projector(c.scene.projectors[0].model.width, c.scene.projectors[0].model.height);
    const CheckerboardPattern pattern = makeCheckerboardPattern(projector, inner);
    const cv::Mat image = capture.render({pattern.image}, 11);
    const CheckerboardDetection d = detectCheckerboard(image, inner);
    ASSERT_TRUE(d.found) << name << ": " << d.reason;
    const cv::Size content(1280, 720);
    const SurfaceFit fit = fitSurface({{projector, pattern.corners, d.corners}}, inner, content, image.size());
    ASSERT_TRUE(fit.ok) << fit.reason;
    const cv::Rect2d& rect = fit.targetRect;
    EXPECT_NEAR(rect.width / rect.height, 16.0 / 9.0, 0.005 * 16.0 / 9.0);
    const Similarity S = Similarity::fill(rect, content);
    const cv::Rect2d interior(rect.x + 0.02 * rect.width, rect.y + 0.02 * rect.height, 0.96 * rect.width, 0.96 * rect.height);
    double sum = 0, worst = 0;
    int n = 0;
    const WarpMap& w = fit.maps[0];
    for (int y = 0; y < projector.height; y += 4)
        for (int x = 0; x < projector.width; x += 4) {
            const float qx = w.mapX.at<float>(y, x), qy = w.mapY.at<float>(y, x);
            if (qx < 0 || qy < 0) continue;
            const auto seen = capture.projectorToCamera(0, Eigen::Vector2d(x, y));
            ASSERT_TRUE(seen.has_value());
            const Eigen::Vector2d belongs = S.toCamera(Eigen::Vector2d(qx, qy));
            const double e = (*seen - belongs).norm();
            sum += e * e;
            ++n;
            if (interior.contains(cv::Point2d(belongs.x(), belongs.y()))) worst = std::max(worst, e);
        }
    const double rms = std::sqrt(sum / std::max(n, 1));
    std::printf("%s %dx%d: map rms %.3f px, interior worst %.3f px over %d pixels, fit rms %.3f px, %d patches\n",
                name.c_str(), inner.width, inner.height, rms, worst, n, fit.mappings[0].rmsCameraPx,
                fit.mappings[0].cellsCamFromProj);
    EXPECT_GT(n, 3000);
    EXPECT_LT(rms, 0.5) << name;
    EXPECT_LT(worst, 1.0) << name;
}

TEST(SurfaceCapture, ConcaveCylinder) { expectGates("cylinder", {28, 21}); }

// Folds 3.5 cm deep every 30 cm, strongly defocused: the corners' sub-pixel
// refinement needs a window of half the local square (a third of it let the
// blur and the noise move the corners 0.48 px RMS, 2.2 px at worst).
TEST(SurfaceCapture, CurtainWaves) { expectGates("curtain", {28, 21}); }

}  // namespace
}  // namespace keystone::vision::surface
