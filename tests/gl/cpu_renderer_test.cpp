// The CPU renderer against OpenCV called directly, and the shared contract.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "gl/cpu_renderer.hpp"
#include "gl/renderer.hpp"
#include "tests/gl/render_test_util.hpp"

namespace keystone::gl {
namespace {

using namespace keystone::gl::testing;

TEST(CpuRenderer, HomographyIsWarpPerspective) {
    const cv::Size in(640, 360), out(854, 480);
    const cv::Mat content = makeTestContent(in);
    const cv::Point2f trap[4] = {{300, 40}, {560, 50}, {820, 450}, {30, 430}};
    const Eigen::Matrix3d H = homographyFromCorners(in, trap);
    CpuRenderer cpu;
    cpu.setContent(content);
    cpu.setHomography(H);
    const cv::Mat got = cpu.render(out);

    // OpenCV inverting the forward map itself: the same up to the last bit
    // of the inverse.
    cv::Matx33d Hcv;
    for (int i = 0; i < 9; ++i) Hcv(i / 3, i % 3) = H(i / 3, i % 3);
    cv::Mat expected;
    cv::warpPerspective(content, expected, cv::Mat(Hcv), out, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    EXPECT_LE(cv::norm(got, expected, cv::NORM_INF), 1.0);
    const double p = psnr(got, expected, cv::Mat(out, CV_8UC1, cv::Scalar(255)));
    std::printf("  CPU renderer vs cv::warpPerspective PSNR %.1f dB\n", p);
    EXPECT_GE(p, 60.0);
}

TEST(CpuRenderer, MapIsRemapWithNegativeBlack) {
    const cv::Size in(200, 100), out(240, 120);
    const cv::Mat content = makeTestContent(in);
    cv::Mat mapX(out, CV_32FC1), mapY(out, CV_32FC1);
    for (int y = 0; y < out.height; ++y)
        for (int x = 0; x < out.width; ++x) {
            mapX.at<float>(y, x) = x * 0.8f + 2.0f * std::sin(y * 0.1f) - 3.0f;  // some negative
            mapY.at<float>(y, x) = y * 0.85f + 0.25f;
        }
    CpuRenderer cpu;
    cpu.setContent(content);
    cpu.setMap(mapX, mapY);
    const cv::Mat got = cpu.render(out);
    cv::Mat expected;
    cv::remap(content, expected, mapX, mapY, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    expected.setTo(0, mapX < 0.0f);
    EXPECT_EQ(cv::norm(got, expected, cv::NORM_INF), 0.0);
    EXPECT_THROW(cpu.draw(cv::Size(10, 10)), std::invalid_argument);
}

TEST(CpuRenderer, BlendMaskAndGreenFrame) {
    const cv::Size size(100, 80);
    CpuRenderer cpu;
    cpu.setContent(cv::Mat(size, CV_8UC3, cv::Scalar(200, 100, 50)));
    cv::Mat mask(size, CV_8UC1, cv::Scalar(255));
    mask(cv::Rect(40, 30, 20, 20)).setTo(0);
    mask(cv::Rect(10, 30, 20, 20)).setTo(64);
    cpu.setBlendMask(mask);
    cpu.setGreenFrame(3);
    const cv::Mat out = cpu.render(size);
    EXPECT_EQ(out.at<cv::Vec3b>(40, 50), cv::Vec3b(0, 0, 0));
    EXPECT_EQ(out.at<cv::Vec3b>(40, 20), cv::Vec3b(50, 25, 13));  // round(c * 64 / 255)
    EXPECT_EQ(out.at<cv::Vec3b>(40, 70), cv::Vec3b(200, 100, 50));
    EXPECT_EQ(out.at<cv::Vec3b>(2, 50), cv::Vec3b(0, 255, 0));
    EXPECT_EQ(out.at<cv::Vec3b>(40, 97), cv::Vec3b(0, 255, 0));
    EXPECT_EQ(out.at<cv::Vec3b>(3, 50), cv::Vec3b(200, 100, 50));
    EXPECT_EQ(out.at<cv::Vec3b>(40, 96), cv::Vec3b(200, 100, 50));
}

TEST(CpuRenderer, NoContentIsBlackAndFramed) {
    CpuRenderer cpu;
    cpu.setGreenFrame(1000);  // wider than the output: all green
    const cv::Mat out = cpu.render(cv::Size(20, 10));
    EXPECT_EQ(out.at<cv::Vec3b>(5, 10), cv::Vec3b(0, 255, 0));
    cpu.setGreenFrame(0);
    EXPECT_EQ(cv::norm(cpu.render(cv::Size(20, 10)), cv::NORM_INF), 0.0);
}

TEST(Renderer, FactoryAndKinds) {
    EXPECT_EQ(parseRendererKind("gl"), RendererKind::Gl);
    EXPECT_EQ(parseRendererKind("cpu"), RendererKind::Cpu);
    EXPECT_THROW(parseRendererKind("vulkan"), std::invalid_argument);
    EXPECT_EQ(makeRenderer(RendererKind::Cpu)->name(), "cpu");
}

}  // namespace
}  // namespace keystone::gl
