// The GL renderer against the CPU reference, on whatever EGL the machine has
// (Mesa llvmpipe headless in CI). Skips without EGL, unless
// KEYSTONE_REQUIRE_EGL=1.
#ifdef KEYSTONE_HAVE_EGL

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <stdexcept>

#include "gl/cpu_renderer.hpp"
#include "gl/egl_context.hpp"
#include "gl/gbm_device.hpp"
#include "gl/gl_renderer.hpp"
#include "gl/warp_geometry.hpp"
#include "tests/gl/render_test_util.hpp"

namespace keystone::gl {
namespace {

using namespace keystone::gl::testing;

class GlRendererTest : public ::testing::Test {
protected:
    void SetUp() override {
        try {
            ctx_.emplace(EglContext::surfaceless());
        } catch (const std::exception& e) {
            if (eglRequired()) FAIL() << "EGL required but unavailable: " << e.what();
            GTEST_SKIP() << "no EGL: " << e.what();
        }
    }

    std::unique_ptr<GlRenderer> makeGl(GlRenderer::MapEncoding enc = GlRenderer::MapEncoding::Auto) {
        GlRenderer::Options o;
        o.mapEncoding = enc;
        return std::make_unique<GlRenderer>(*ctx_, o);
    }

    std::optional<EglContext> ctx_;
};

TEST_F(GlRendererTest, ContextIsGles2OrBetter) {
    EXPECT_GE(ctx_->glesMajorVersion(), 2);
    EXPECT_FALSE(ctx_->describe().empty());
    EXPECT_FALSE(ctx_->hasSurface());
}

TEST_F(GlRendererTest, IdentityIsExact) {
    const cv::Size size(321, 203);  // odd sizes: unpack alignment, rounding
    const cv::Mat content = makeTestContent(size);
    auto gl = makeGl();
    gl->setContent(content);
    const cv::Mat out = gl->render(size);
    ASSERT_EQ(out.type(), CV_8UC3);
    ASSERT_EQ(out.size(), size);
    EXPECT_EQ(cv::norm(out, content, cv::NORM_INF), 0.0);
}

TEST_F(GlRendererTest, HomographyMatchesWarpPerspective) {
    const cv::Size in(640, 360), out(854, 480);
    const cv::Mat content = makeTestContent(in);
    auto gl = makeGl();
    CpuRenderer cpu;
    gl->setContent(content);
    cpu.setContent(content);
    for (const auto& c : homographyCases(in, out)) {
        gl->setHomography(c.H_out_in);
        cpu.setHomography(c.H_out_in);
        const cv::Mat g = gl->render(out), r = cpu.render(out);
        const cv::Mat interior = interiorOfHomography(c.H_out_in, in, out, 2);
        ASSERT_GT(countNonZero(interior), out.area() / 10) << c.name;
        const double p = psnr(g, r, interior);
        std::printf("  GL vs CPU homography, %-40s PSNR %.1f dB\n", c.name, p);
        EXPECT_GE(p, 40.0) << c.name;
        // Far outside the content both are black.
        cv::Mat outside;
        cv::Mat whiteIn(in, CV_8UC1, cv::Scalar(255)), covered;
        cv::Matx33d H;
        for (int i = 0; i < 9; ++i) H(i / 3, i % 3) = c.H_out_in(i / 3, i % 3);
        cv::warpPerspective(whiteIn, covered, cv::Mat(H), out, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
        cv::dilate(covered, covered, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
        outside = covered == 0;
        cv::Mat grey;
        cv::cvtColor(g, grey, cv::COLOR_BGR2GRAY);
        EXPECT_EQ(cv::countNonZero(grey & outside), 0) << c.name << ": GL drew outside the content";
    }
}

TEST_F(GlRendererTest, Homography1080pMatches) {
    const cv::Size in(1280, 720), out(1920, 1080);
    const cv::Mat content = makeTestContent(in);
    const cv::Point2f trap[4] = {{400, 60}, {1500, 20}, {1880, 1060}, {20, 1000}};
    const Eigen::Matrix3d H = homographyFromCorners(in, trap);
    auto gl = makeGl();
    CpuRenderer cpu;
    gl->setContent(content);
    cpu.setContent(content);
    gl->setHomography(H);
    cpu.setHomography(H);
    const double p = psnr(gl->render(out), cpu.render(out), interiorOfHomography(H, in, out, 2));
    std::printf("  GL vs CPU homography 1080p keystone PSNR %.1f dB\n", p);
    EXPECT_GE(p, 40.0);
}

// A non-planar map: a bulge (barrel-like) with a strip where nothing is
// shown and a region that points outside the content.
void makeBulgeMap(cv::Size out, cv::Size in, cv::Mat& mapX, cv::Mat& mapY) {
    mapX.create(out, CV_32FC1);
    mapY.create(out, CV_32FC1);
    const double cx = out.width / 2.0, cy = out.height / 2.0;
    for (int y = 0; y < out.height; ++y)
        for (int x = 0; x < out.width; ++x) {
            const double dx = (x - cx) / cx, dy = (y - cy) / cy;
            const double r2 = dx * dx + dy * dy;
            const double k = 1.0 + 0.18 * r2;
            double u = (in.width / 2.0) + dx * k * in.width * 0.52 + 3.0 * std::sin(y / 23.0);
            double v = (in.height / 2.0) + dy * k * in.height * 0.52;
            if (x < 20) u = v = -1.0;  // nothing shown
            mapX.at<float>(y, x) = static_cast<float>(u);
            mapY.at<float>(y, x) = static_cast<float>(v);
        }
}

TEST_F(GlRendererTest, MapMatchesRemapForEveryEncoding) {
    const cv::Size in(640, 360), out(854, 480);
    const cv::Mat content = makeTestContent(in);
    cv::Mat mapX, mapY;
    makeBulgeMap(out, in, mapX, mapY);
    CpuRenderer cpu;
    cpu.setContent(content);
    cpu.setMap(mapX, mapY);
    const cv::Mat ref = cpu.render(out);
    const cv::Mat interior = interiorOfMap(mapX, mapY, in, 2);
    ASSERT_GT(countNonZero(interior), out.area() / 2);

    using E = GlRenderer::MapEncoding;
    for (E enc : {E::Auto, E::Rg32f, E::LaFloat, E::Rgba8}) {
        if (enc == E::Rg32f && ctx_->glesMajorVersion() < 3) continue;
        if (enc == E::LaFloat && ctx_->glesMajorVersion() < 3 && !ctx_->hasGlExtension("GL_OES_texture_float"))
            continue;
        auto gl = makeGl(enc);
        gl->setContent(content);
        gl->setMap(mapX, mapY);
        const cv::Mat g = gl->render(out);
        const double p = psnr(g, ref, interior);
        static const char* const names[] = {"auto", "rg32f", "la-float", "rgba8"};
        std::printf("  GL vs CPU map, encoding %-8s PSNR %.1f dB\n", names[static_cast<int>(enc)], p);
        EXPECT_GE(p, 40.0) << names[static_cast<int>(enc)];
        // Negative map: exactly black.
        EXPECT_EQ(cv::norm(g(cv::Rect(0, 0, 20, out.height)), cv::NORM_INF), 0.0);
    }
}

TEST_F(GlRendererTest, MapKeepsSubpixelPrecisionFarFromTheOrigin) {
    // 1/8 px steps around x = 1100: a map read at fp16 (mediump) would
    // round them to 1 px there; every encoding must resolve them.
    const cv::Size in(1280, 64), out(64, 8);
    const cv::Mat content = makeTestContent(in);
    cv::Mat mapX(out, CV_32FC1), mapY(out, CV_32FC1);
    for (int y = 0; y < out.height; ++y)
        for (int x = 0; x < out.width; ++x) {
            mapX.at<float>(y, x) = 1100.0f + 0.125f * x;
            mapY.at<float>(y, x) = 20.0f + 0.25f * y;
        }
    CpuRenderer cpu;
    cpu.setContent(content);
    cpu.setMap(mapX, mapY);
    const cv::Mat ref = cpu.render(out);
    using E = GlRenderer::MapEncoding;
    for (E enc : {E::Auto, E::Rgba8}) {
        auto gl = makeGl(enc);
        gl->setContent(content);
        gl->setMap(mapX, mapY);
        EXPECT_LE(cv::norm(gl->render(out), ref, cv::NORM_INF), 2.0) << static_cast<int>(enc);
    }
}

TEST_F(GlRendererTest, BlendMaskMultiplies) {
    const cv::Size size(400, 300);
    const cv::Mat content = makeTestContent(size);
    auto gl = makeGl();
    gl->setContent(content);
    const cv::Mat plain = gl->render(size);

    // A horizontal ramp from 0 to 1, zero in one block.
    cv::Mat mask(size, CV_32FC1);
    for (int x = 0; x < size.width; ++x) mask.col(x).setTo(x / double(size.width - 1));
    mask(cv::Rect(50, 200, 80, 60)).setTo(0.0);
    gl->setBlendMask(mask);
    const cv::Mat masked = gl->render(size);

    cv::Mat mask8, mask3, expected;
    mask.convertTo(mask8, CV_8U, 255.0);
    cv::merge(std::vector<cv::Mat>{mask8, mask8, mask8}, mask3);
    cv::multiply(plain, mask3, expected, 1.0 / 255.0);
    EXPECT_LE(cv::norm(masked, expected, cv::NORM_INF), 1.0);
    EXPECT_EQ(cv::norm(masked(cv::Rect(50, 200, 80, 60)), cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(masked.col(size.width - 1), plain.col(size.width - 1), cv::NORM_INF), 0.0);

    CpuRenderer cpu;
    cpu.setContent(content);
    cpu.setBlendMask(mask);
    EXPECT_LE(cv::norm(cpu.render(size), masked, cv::NORM_INF), 1.0);

    gl->setBlendMask(cv::Mat());  // removed again
    EXPECT_EQ(cv::norm(gl->render(size), plain, cv::NORM_INF), 0.0);

    EXPECT_THROW(gl->setBlendMask(cv::Mat(size, CV_16UC1)), std::invalid_argument);
    gl->setBlendMask(cv::Mat(cv::Size(10, 10), CV_8UC1, cv::Scalar(255)));
    EXPECT_THROW(gl->draw(size), std::invalid_argument);
}

TEST_F(GlRendererTest, GreenFrameOnTheOuterEdge) {
    const cv::Size size(320, 240);
    const int px = 6;
    auto gl = makeGl();
    gl->setContent(cv::Mat(size, CV_8UC3, cv::Scalar(40, 90, 200)));
    gl->setBlendMask(cv::Mat(size, CV_32FC1, cv::Scalar(0.5)));  // the frame is not masked
    gl->setGreenFrame(px);
    const cv::Mat out = gl->render(size);
    const cv::Vec3b green(0, 255, 0);
    for (int y = 0; y < size.height; ++y)
        for (int x = 0; x < size.width; ++x) {
            const int d = std::min({x, y, size.width - 1 - x, size.height - 1 - y});
            if (d < px) {
                ASSERT_EQ(out.at<cv::Vec3b>(y, x), green) << x << "," << y;
            } else if (d == px) {
                ASSERT_NE(out.at<cv::Vec3b>(y, x), green) << x << "," << y;
            }
        }
    EXPECT_EQ(out.at<cv::Vec3b>(120, 160), cv::Vec3b(20, 45, 100));

    CpuRenderer cpu;
    cpu.setContent(cv::Mat(size, CV_8UC3, cv::Scalar(40, 90, 200)));
    cpu.setBlendMask(cv::Mat(size, CV_32FC1, cv::Scalar(0.5)));
    cpu.setGreenFrame(px);
    EXPECT_EQ(cv::norm(cpu.render(size), out, cv::NORM_INF), 0.0);
}

TEST_F(GlRendererTest, LatestContentWinsAcrossBothSlots) {
    const cv::Size size(64, 48);
    auto gl = makeGl();
    for (int i = 0; i < 5; ++i) {
        const cv::Scalar colour(10 * i, 20 + i, 200 - i);
        gl->setContent(cv::Mat(size, CV_8UC3, colour));
        const cv::Mat out = gl->render(size);
        ASSERT_EQ(out.at<cv::Vec3b>(24, 32), cv::Vec3b(uchar(10 * i), uchar(20 + i), uchar(200 - i))) << i;
    }
    // A size change reallocates; grey content is converted.
    gl->setContent(cv::Mat(cv::Size(33, 17), CV_8UC1, cv::Scalar(77)));
    EXPECT_EQ(gl->render(cv::Size(33, 17)).at<cv::Vec3b>(8, 16), cv::Vec3b(77, 77, 77));
    gl->setContent(cv::Mat());
    EXPECT_EQ(cv::norm(gl->render(size), cv::NORM_INF), 0.0);
}

TEST_F(GlRendererTest, WithoutPixelUnpackBufferSameResult) {
    const cv::Size size(200, 120);
    const cv::Mat content = makeTestContent(size);
    GlRenderer::Options o;
    o.pixelUnpackBuffer = false;
    GlRenderer plain(*ctx_, o);
    auto pbo = makeGl();
    plain.setContent(content);
    pbo->setContent(content);
    EXPECT_EQ(cv::norm(plain.render(size), pbo->render(size), cv::NORM_INF), 0.0);
}

TEST_F(GlRendererTest, TwoContextsCoexist) {
    // The surfaceless display is shared: destroying one context must not
    // terminate the other's display.
    const cv::Size size(32, 32);
    auto first = std::make_unique<GlRenderer>(EglContext::surfaceless());
    GlRenderer second(EglContext::surfaceless());
    first->setContent(cv::Mat(size, CV_8UC3, cv::Scalar(1, 2, 3)));
    second.setContent(cv::Mat(size, CV_8UC3, cv::Scalar(4, 5, 6)));
    EXPECT_EQ(first->render(size).at<cv::Vec3b>(0, 0), cv::Vec3b(1, 2, 3));
    EXPECT_EQ(second.render(size).at<cv::Vec3b>(0, 0), cv::Vec3b(4, 5, 6));
    first.reset();
    EXPECT_EQ(second.render(size).at<cv::Vec3b>(0, 0), cv::Vec3b(4, 5, 6));
    // And the fixture's context still works after the others are gone.
    auto gl = makeGl();
    gl->setContent(cv::Mat(size, CV_8UC3, cv::Scalar(7, 8, 9)));
    EXPECT_EQ(gl->render(size).at<cv::Vec3b>(5, 5), cv::Vec3b(7, 8, 9));
}

TEST_F(GlRendererTest, BadArguments) {
    auto gl = makeGl();
    cv::Mat mx(cv::Size(10, 10), CV_32FC1, cv::Scalar(0)), my = mx.clone();
    EXPECT_THROW(gl->setMap(mx, cv::Mat(cv::Size(10, 11), CV_32FC1)), std::invalid_argument);
    EXPECT_THROW(gl->setMap(cv::Mat(cv::Size(10, 10), CV_64FC1), my), std::invalid_argument);
    gl->setMap(mx, my);
    EXPECT_THROW(gl->draw(cv::Size(11, 10)), std::invalid_argument);
    EXPECT_THROW(gl->setHomography(Eigen::Matrix3d::Zero()), std::invalid_argument);
    EXPECT_THROW(gl->setContent(cv::Mat(cv::Size(4, 4), CV_32FC3)), std::invalid_argument);
    EXPECT_THROW(gl->draw(cv::Size(0, 10)), std::invalid_argument);
}

TEST(GlWarpGeometry, PixelCentresMapThroughTheChain) {
    // The NDC of output pixel centre p, pushed through M, lands on the
    // texcoord of content pixel H^-1 p.
    const cv::Size in(640, 360), out(854, 480);
    const cv::Point2f trap[4] = {{300, 40}, {560, 50}, {820, 450}, {30, 430}};
    const Eigen::Matrix3d H = homographyFromCorners(in, trap);
    for (bool flip : {false, true}) {
        const Eigen::Matrix3d M = ndcToContentTexcoord(H, in, out, flip, 1);
        for (const Eigen::Vector2d& p : {Eigen::Vector2d(0, 0), Eigen::Vector2d(853, 479), Eigen::Vector2d(400, 200)}) {
            const double nx = (p.x() + 0.5) / out.width * 2 - 1;
            const double row = flip ? out.height - 1 - p.y() : p.y();
            const double ny = (row + 0.5) / out.height * 2 - 1;
            const Eigen::Vector3d t = M * Eigen::Vector3d(nx, ny, 1);
            const Eigen::Vector3d q = H.inverse() * Eigen::Vector3d(p.x(), p.y(), 1);
            EXPECT_NEAR(t.x() / t.z(), (q.x() / q.z() + 1.5) / (in.width + 2), 1e-9);
            EXPECT_NEAR(t.y() / t.z(), (q.y() / q.z() + 1.5) / (in.height + 2), 1e-9);
        }
    }
}

TEST(GlGbm, RendersOnADrmDevice) {
#ifdef KEYSTONE_HAVE_GBM
    const auto node = GbmDevice::findNode();
    if (!node) GTEST_SKIP() << "no /dev/dri/renderD* or card*";
    GbmDevice dev = GbmDevice::open(*node);
    GlRenderer gl(EglContext::gbm(dev.get()));
    const cv::Size in(320, 180), out(400, 240);
    const cv::Mat content = makeTestContent(in);
    const cv::Point2f trap[4] = {{100, 10}, {300, 20}, {390, 230}, {10, 220}};
    const Eigen::Matrix3d H = homographyFromCorners(in, trap);
    CpuRenderer cpu;
    gl.setContent(content);
    cpu.setContent(content);
    gl.setHomography(H);
    cpu.setHomography(H);
    EXPECT_GE(psnr(gl.render(out), cpu.render(out), interiorOfHomography(H, in, out, 2)), 40.0);
#else
    GTEST_SKIP() << "built without KEYSTONE_KMS";
#endif
}

}  // namespace
}  // namespace keystone::gl

#endif  // KEYSTONE_HAVE_EGL
