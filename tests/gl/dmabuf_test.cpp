// dma-buf content in the GL renderer: the capability query wherever there is
// EGL, and real imports where a DRM device gives a dma-buf to import (a
// linear GBM buffer, exported with gbm_bo_get_fd) and its EGL display takes
// it. Machines without /dev/dri (the development machine) skip the imports;
// tests/vm/gl_dmabuf.sh runs them in a qemu guest with virtio-gpu, where
// Mesa's kms_swrast imports, and sets KEYSTONE_REQUIRE_DMABUF=1 so that a
// skip there fails.
#ifdef KEYSTONE_HAVE_EGL

#include <gtest/gtest.h>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "gl/cpu_renderer.hpp"
#include "gl/dmabuf_image.hpp"
#include "gl/egl_context.hpp"
#include "gl/gl_renderer.hpp"
#include "tests/gl/render_test_util.hpp"

#ifdef KEYSTONE_HAVE_GBM
#include <gbm.h>

#include "drivers/unique_fd.hpp"
#include "gl/gbm_device.hpp"
#endif

namespace keystone::gl {
namespace {

using namespace keystone::gl::testing;

constexpr std::uint32_t fourcc(char a, char b, char c, char d) {
    return static_cast<std::uint32_t>(a) | static_cast<std::uint32_t>(b) << 8 | static_cast<std::uint32_t>(c) << 16 |
           static_cast<std::uint32_t>(d) << 24;
}
constexpr std::uint32_t kXrgb8888 = fourcc('X', 'R', '2', '4');  // bytes B, G, R, X

// Set where the imports must run (the VM test): a skip then fails.
bool dmaBufRequired() {
    const char* v = std::getenv("KEYSTONE_REQUIRE_DMABUF");
    return v && std::string(v) == "1";
}

TEST(DmaBufSupport, FourccNames) {
    EXPECT_EQ(fourccName(kXrgb8888), "XR24");
    EXPECT_EQ(fourccName(fourcc('N', 'V', '1', '2')), "NV12");
    EXPECT_EQ(fourccName(0x01020304u), "0x1020304");
}

// Runs wherever EGL does: the answer is either "no, because ..." with the
// renderer refusing a frame with that reason, or "yes" with a usable
// description.
TEST(DmaBufSupport, SurfacelessSaysWhatItOffers) {
    std::optional<EglContext> ctx;
    try {
        ctx.emplace(EglContext::surfaceless());
    } catch (const std::exception& e) {
        if (eglRequired()) FAIL() << "EGL required but unavailable: " << e.what();
        GTEST_SKIP() << "no EGL: " << e.what();
    }
    const DmaBufSupport s = queryDmaBufSupport(*ctx);
    std::printf("  surfaceless: %s\n", s.describe().c_str());
    GlRenderer gl(*ctx);
    EXPECT_EQ(gl.dmaBufSupport().import, s.import);
    if (!s.import) {
        ASSERT_FALSE(s.reason.empty());
        EXPECT_NE(s.reason.find("GL"), std::string::npos) << s.reason;  // names an EGL_ or GL_ extension
        DmaBufFrame frame;
        frame.width = frame.height = 4;
        frame.fourcc = kXrgb8888;
        frame.planes[0] = {0, 0, 16};
        try {
            gl.setDmaBufContent(frame);
            FAIL() << "setDmaBufContent did not refuse a frame on a display without import";
        } catch (const std::runtime_error& e) {
            EXPECT_NE(std::string(e.what()).find(s.reason), std::string::npos) << e.what();
        }
        EXPECT_EQ(gl.dmaBufImports(), 0u);
    } else {
        EXPECT_TRUE(s.reason.empty());
        EXPECT_TRUE(s.texture2D || s.external);
        if (s.formatsKnown) {
            EXPECT_FALSE(s.formats.empty());
        }
    }
}

#ifdef KEYSTONE_HAVE_GBM

// A linear buffer on a DRM device, exported as a dma-buf: the stand-in for
// a frame another driver produced.
class GbmBuffer {
public:
    GbmBuffer(gbm_bo* bo, int fd) : bo_(bo), fd_(fd) {}
    GbmBuffer(GbmBuffer&& o) noexcept : bo_(std::exchange(o.bo_, nullptr)), fd_(std::move(o.fd_)) {}
    GbmBuffer(const GbmBuffer&) = delete;
    GbmBuffer& operator=(const GbmBuffer&) = delete;
    ~GbmBuffer() {
        fd_.reset();
        if (bo_) gbm_bo_destroy(bo_);
    }

    static std::optional<GbmBuffer> make(gbm_device* dev, cv::Size size, std::uint32_t format) {
        gbm_bo* bo = gbm_bo_create(dev, static_cast<std::uint32_t>(size.width), static_cast<std::uint32_t>(size.height),
                                   format, GBM_BO_USE_LINEAR | GBM_BO_USE_RENDERING);
        if (!bo) return std::nullopt;
        const int fd = gbm_bo_get_fd(bo);
        if (fd < 0) {
            gbm_bo_destroy(bo);
            return std::nullopt;
        }
        return GbmBuffer(bo, fd);
    }

    // Writes BGR content as XRGB8888, whose bytes are B, G, R, X: BGRA.
    void write(const cv::Mat& bgr) {
        std::uint32_t stride = 0;
        void* mapData = nullptr;
        void* p = gbm_bo_map(bo_, 0, 0, gbm_bo_get_width(bo_), gbm_bo_get_height(bo_), GBM_BO_TRANSFER_WRITE, &stride,
                             &mapData);
        ASSERT_NE(p, nullptr) << "gbm_bo_map failed";
        cv::Mat mapped(bgr.size(), CV_8UC4, p, stride);
        cv::cvtColor(bgr, mapped, cv::COLOR_BGR2BGRA);
        gbm_bo_unmap(bo_, mapData);
    }

    DmaBufFrame frame() const {
        DmaBufFrame f;
        f.width = static_cast<int>(gbm_bo_get_width(bo_));
        f.height = static_cast<int>(gbm_bo_get_height(bo_));
        f.fourcc = gbm_bo_get_format(bo_);
        f.planes[0] = {fd_.get(), gbm_bo_get_offset(bo_, 0), gbm_bo_get_stride(bo_)};
        // DRM_FORMAT_MOD_INVALID where GBM leaves the layout implicit.
        f.modifier = gbm_bo_get_modifier(bo_);
        return f;
    }
    // Another fd of the same dma-buf.
    drivers::UniqueFd exportAgain() const { return drivers::UniqueFd(gbm_bo_get_fd(bo_)); }

private:
    gbm_bo* bo_;
    drivers::UniqueFd fd_;
};

// The DRM device of the imports: the first node whose GBM allocates a
// linear XRGB8888 buffer (card nodes first: kms_swrast's dumb buffers are
// not allowed on render nodes), with an EGL context on it.
class DmaBufImportTest : public ::testing::Test {
protected:
    void SetUp() override {
        std::string tried;
        std::vector<std::string> nodes;
        std::error_code ec;
        for (const auto& e : std::filesystem::directory_iterator("/dev/dri", ec)) nodes.push_back(e.path().string());
        std::sort(nodes.begin(), nodes.end());  // card* before renderD*
        for (const std::string& node : nodes) {
            try {
                GbmDevice dev = GbmDevice::open(node);
                if (!GbmBuffer::make(dev.get(), {16, 16}, kXrgb8888)) {
                    tried += "; " + node + ": no linear XRGB8888 GBM buffer";
                    continue;
                }
                node_ = node;
                device_.emplace(std::move(dev));
                break;
            } catch (const std::exception& e) {
                tried += "; " + node + ": " + e.what();
            }
        }
        if (!device_) {
            if (nodes.empty()) tried = "; no DRM device (/dev/dri has no node)";
            // What the one platform left would do with a buffer, for the
            // record: Mesa's surfaceless llvmpipe has no import.
            std::string surfaceless;
            try {
                surfaceless = queryDmaBufSupport(EglContext::surfaceless()).describe();
            } catch (const std::exception& e) {
                surfaceless = e.what();
            }
            skipOrFail("no dma-buf source: " + tried.substr(2) + "; surfaceless EGL: " + surfaceless);
            return;
        }
        try {
            ctx_.emplace(EglContext::gbm(device_->get()));
        } catch (const std::exception& e) {
            skipOrFail("no EGL on " + node_ + ": " + e.what());
            return;
        }
        const DmaBufSupport s = queryDmaBufSupport(*ctx_);
        std::printf("  %s (%s): %s\n", node_.c_str(), ctx_->describe().c_str(), s.describe().c_str());
        if (!s.import) {
            skipOrFail(node_ + ": " + s.reason);
        } else if (!s.offersFormat(kXrgb8888)) {
            skipOrFail(node_ + ": XR24 is not importable: " + s.describe());
        }
    }

    void skipOrFail(const std::string& why) {
        if (dmaBufRequired()) FAIL() << "dma-buf import required: " << why;
        GTEST_SKIP() << why;
    }

    GbmBuffer buffer(const cv::Mat& content) {
        auto b = GbmBuffer::make(device_->get(), content.size(), kXrgb8888);
        if (!b) throw std::runtime_error("gbm_bo_create failed on " + node_);
        b->write(content);
        return std::move(*b);
    }

    std::unique_ptr<GlRenderer> makeGl(DmaBufImages::Target target = DmaBufImages::Target::Auto,
                                       std::size_t cacheSize = 8) {
        GlRenderer::Options o;
        o.dmaBufTarget = target;
        o.dmaBufCacheSize = cacheSize;
        return std::make_unique<GlRenderer>(*ctx_, o);
    }

    std::string node_;
    std::optional<GbmDevice> device_;
    std::optional<EglContext> ctx_;
};

TEST_F(DmaBufImportTest, IdentityIsExact) {
    const cv::Size size(321, 203);
    const cv::Mat content = makeTestContent(size);
    GbmBuffer buf = buffer(content);
    auto gl = makeGl();
    gl->setDmaBufContent(buf.frame());
    const cv::Mat out = gl->render(size);
    EXPECT_EQ(cv::norm(out, content, cv::NORM_INF), 0.0);
    EXPECT_EQ(gl->dmaBufImports(), 1u);
}

// The pixels of an imported frame warped by each homography of the
// renderer tests against OpenCV's warpPerspective of the same content:
// over the interior like the uploaded path, and over the whole frame, which
// includes the half-pixel fade at the content's edge that the shader does
// for imported images, and black everywhere outside.
void expectHomographiesMatch(GlRenderer& gl, const cv::Mat& content, cv::Size out, const char* what) {
    CpuRenderer cpu;
    cpu.setContent(content);
    const cv::Mat everywhere(out, CV_8UC1, cv::Scalar(255));
    for (const auto& c : homographyCases(content.size(), out)) {
        gl.setHomography(c.H_out_in);
        cpu.setHomography(c.H_out_in);
        const cv::Mat g = gl.render(out), r = cpu.render(out);
        const cv::Mat interior = interiorOfHomography(c.H_out_in, content.size(), out, 2);
        ASSERT_GT(countNonZero(interior), out.area() / 10) << c.name;
        const double pInterior = psnr(g, r, interior), pAll = psnr(g, r, everywhere);
        std::printf("  %s vs OpenCV, %-40s PSNR interior %.1f dB, whole frame %.1f dB, max diff %.0f\n", what, c.name,
                    pInterior, pAll, cv::norm(g, r, cv::NORM_INF));
        EXPECT_GE(pInterior, 40.0) << c.name;
        EXPECT_GE(pAll, 40.0) << c.name << ": the edge of the imported content differs from BORDER_CONSTANT";
        // Off the content, nothing: compare where OpenCV's warp of white
        // (dilated by 2 px) is black.
        cv::Mat covered;
        cv::Matx33d H;
        for (int i = 0; i < 9; ++i) H(i / 3, i % 3) = c.H_out_in(i / 3, i % 3);
        cv::warpPerspective(cv::Mat(content.size(), CV_8UC1, cv::Scalar(255)), covered, cv::Mat(H), out,
                            cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
        cv::dilate(covered, covered, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
        cv::Mat grey;
        cv::cvtColor(g, grey, cv::COLOR_BGR2GRAY);
        EXPECT_EQ(cv::countNonZero(grey & (covered == 0)), 0) << c.name << ": drawn outside the content";
    }
}

TEST_F(DmaBufImportTest, HomographyMatchesWarpPerspective) {
    const cv::Size in(640, 360), out(854, 480);
    const cv::Mat content = makeTestContent(in);
    GbmBuffer buf = buffer(content);
    auto gl = makeGl();
    gl->setDmaBufContent(buf.frame());
    expectHomographiesMatch(*gl, content, out, "dma-buf");
    EXPECT_EQ(gl->dmaBufImports(), 1u);
    // For the record: the time of a frame shown from the cached import
    // against one uploaded, each drawn and finished, and the uploaded
    // path's PSNR on the same driver.
    auto uploaded = makeGl();
    auto msPerFrame = [&](GlRenderer& r, auto&& show) {
        r.setHomography(homographyCases(in, out).back().H_out_in);
        show();
        r.draw(out);
        r.finish();
        const auto t0 = std::chrono::steady_clock::now();
        for (int i = 0; i < 10; ++i) {
            show();
            r.draw(out);
            r.finish();
        }
        return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / 10;
    };
    const double msImported = msPerFrame(*gl, [&] { gl->setDmaBufContent(buf.frame()); });
    const double msUploaded = msPerFrame(*uploaded, [&] { uploaded->setContent(content); });
    std::printf("  new frame + draw + finish, 640x360 -> 854x480: dma-buf %.2f ms, uploaded %.2f ms\n", msImported,
                msUploaded);
    EXPECT_EQ(gl->dmaBufImports(), 1u);
    uploaded->setContent(content);
    CpuRenderer cpu;
    cpu.setContent(content);
    for (const auto& c : homographyCases(in, out)) {
        uploaded->setHomography(c.H_out_in);
        cpu.setHomography(c.H_out_in);
        std::printf("  uploaded vs OpenCV, %-40s PSNR interior %.1f dB\n", c.name,
                    psnr(uploaded->render(out), cpu.render(out), interiorOfHomography(c.H_out_in, in, out, 2)));
    }
}

TEST_F(DmaBufImportTest, MapWarpMatchesRemap) {
    const cv::Size in(640, 360), out(854, 480);
    const cv::Mat content = makeTestContent(in);
    // A wavy map that leaves the content on the left and right, with a
    // strip where nothing is shown.
    cv::Mat mapX(out, CV_32FC1), mapY(out, CV_32FC1);
    for (int y = 0; y < out.height; ++y)
        for (int x = 0; x < out.width; ++x) {
            mapX.at<float>(y, x) = static_cast<float>((x - 60) * 0.9 + 4.0 * std::sin(y / 17.0));
            mapY.at<float>(y, x) = static_cast<float>(y * 0.8 - 10.0 + 3.0 * std::cos(x / 29.0));
            if (y < 12) mapX.at<float>(y, x) = mapY.at<float>(y, x) = -1.0f;
        }
    CpuRenderer cpu;
    cpu.setContent(content);
    cpu.setMap(mapX, mapY);
    const cv::Mat ref = cpu.render(out);
    GbmBuffer buf = buffer(content);
    auto gl = makeGl();
    gl->setDmaBufContent(buf.frame());
    gl->setMap(mapX, mapY);
    const cv::Mat g = gl->render(out);
    const double pInterior = psnr(g, ref, interiorOfMap(mapX, mapY, in, 2));
    const double pAll = psnr(g, ref, cv::Mat(out, CV_8UC1, cv::Scalar(255)));
    std::printf("  dma-buf map vs OpenCV remap: PSNR interior %.1f dB, whole frame %.1f dB\n", pInterior, pAll);
    EXPECT_GE(pInterior, 40.0);
    EXPECT_GE(pAll, 40.0);
    EXPECT_EQ(cv::norm(g(cv::Rect(0, 0, out.width, 12)), cv::NORM_INF), 0.0);
}

// The external-image path (samplerExternalOES), which drivers take for what
// they cannot sample as GL_TEXTURE_2D, forced here on an RGB buffer.
TEST_F(DmaBufImportTest, ExternalTargetMatchesToo) {
    if (!queryDmaBufSupport(*ctx_).external) {
        skipOrFail("the context lacks GL_OES_EGL_image_external");
        return;
    }
    const cv::Size in(640, 360), out(854, 480);
    const cv::Mat content = makeTestContent(in);
    GbmBuffer buf = buffer(content);
    auto gl = makeGl(DmaBufImages::Target::External);
    gl->setDmaBufContent(buf.frame());
    EXPECT_EQ(cv::norm(gl->render(in), content, cv::NORM_INF), 0.0);
    expectHomographiesMatch(*gl, content, out, "dma-buf external");
}

// A producer's ring of three buffers, shown in turn: each is imported once,
// a buffer shows what it holds when shown again, another fd of the same
// dma-buf is the same buffer, and a full cache or forget() re-imports.
TEST_F(DmaBufImportTest, RingIsImportedOnceEach) {
    const cv::Size size(96, 64);
    std::vector<GbmBuffer> ring;
    auto colour = [](int frame) { return cv::Vec3b(uchar(20 + 7 * frame), uchar(200 - 5 * frame), uchar(3 * frame)); };
    auto gl = makeGl();
    for (int i = 0; i < 3; ++i) ring.push_back(buffer(cv::Mat(size, CV_8UC3, cv::Scalar(colour(i)))));
    for (int frame = 0; frame < 12; ++frame) {
        GbmBuffer& b = ring[static_cast<std::size_t>(frame % 3)];
        if (frame >= 3) b.write(cv::Mat(size, CV_8UC3, cv::Scalar(colour(frame))));  // the producer's next frame
        gl->setDmaBufContent(b.frame());
        ASSERT_EQ(gl->render(size).at<cv::Vec3b>(32, 48), colour(frame)) << "frame " << frame;
    }
    EXPECT_EQ(gl->dmaBufImports(), 3u);
    EXPECT_EQ(gl->dmaBufsCached(), 3u);

    // The same buffer through a new fd: no import.
    drivers::UniqueFd again = ring[0].exportAgain();
    ASSERT_TRUE(again);
    DmaBufFrame f = ring[0].frame();
    ASSERT_NE(f.planes[0].fd, again.get());
    f.planes[0].fd = again.get();
    gl->setDmaBufContent(f);
    EXPECT_EQ(gl->dmaBufImports(), 3u);
    EXPECT_EQ(gl->render(size).at<cv::Vec3b>(0, 0), colour(9));

    // Forgetting the shown buffer clears the content; showing it imports.
    gl->forgetDmaBuf(f);
    EXPECT_EQ(gl->dmaBufsCached(), 2u);
    EXPECT_EQ(cv::norm(gl->render(size), cv::NORM_INF), 0.0);
    gl->setDmaBufContent(ring[0].frame());
    EXPECT_EQ(gl->dmaBufImports(), 4u);
    gl->forgetDmaBufs();
    EXPECT_EQ(gl->dmaBufsCached(), 0u);

    // Caller-given ids instead of inodes.
    auto byId = makeGl();
    for (int frame = 0; frame < 6; ++frame) {
        DmaBufFrame g = ring[static_cast<std::size_t>(frame % 3)].frame();
        g.bufferId = 100 + static_cast<std::uint64_t>(frame % 3);
        byId->setDmaBufContent(g);
    }
    EXPECT_EQ(byId->dmaBufImports(), 3u);

    // A cache smaller than the ring: every show imports, and old entries go.
    auto small = makeGl(DmaBufImages::Target::Auto, 2);
    for (int frame = 0; frame < 6; ++frame) {
        small->setDmaBufContent(ring[static_cast<std::size_t>(frame % 3)].frame());
        ASSERT_EQ(small->render(size).at<cv::Vec3b>(1, 1), colour(9 + frame % 3)) << "frame " << frame;
    }
    EXPECT_EQ(small->dmaBufImports(), 6u);
    EXPECT_EQ(small->dmaBufsCached(), 2u);

    // Uploaded content replaces imported content and back.
    gl->setContent(cv::Mat(size, CV_8UC3, cv::Scalar(1, 2, 3)));
    EXPECT_EQ(gl->render(size).at<cv::Vec3b>(5, 5), cv::Vec3b(1, 2, 3));
    gl->setDmaBufContent(ring[1].frame());
    EXPECT_EQ(gl->render(size).at<cv::Vec3b>(5, 5), colour(10));
}

// The same memory described another way is imported again, replacing the
// old import: here XB24 (bytes R, G, B, X), which swaps red and blue.
TEST_F(DmaBufImportTest, SameBufferReadAnotherWayIsImportedAgain) {
    const cv::Size size(64, 48);
    GbmBuffer buf = buffer(cv::Mat(size, CV_8UC3, cv::Scalar(10, 20, 30)));
    auto gl = makeGl();
    DmaBufFrame f = buf.frame();
    gl->setDmaBufContent(f);
    EXPECT_EQ(gl->render(size).at<cv::Vec3b>(10, 10), cv::Vec3b(10, 20, 30));
    f.fourcc = fourcc('X', 'B', '2', '4');
    gl->setDmaBufContent(f);
    EXPECT_EQ(gl->render(size).at<cv::Vec3b>(10, 10), cv::Vec3b(30, 20, 10));
    EXPECT_EQ(gl->dmaBufImports(), 2u);
    EXPECT_EQ(gl->dmaBufsCached(), 1u);
}

TEST_F(DmaBufImportTest, RefusesWhatItCannotImport) {
    const cv::Size size(64, 48);
    GbmBuffer buf = buffer(cv::Mat(size, CV_8UC3, cv::Scalar(10, 20, 30)));
    auto gl = makeGl();
    gl->setDmaBufContent(buf.frame());
    const DmaBufFrame good = buf.frame();

    DmaBufFrame f = good;
    f.planeCount = 0;
    EXPECT_THROW(gl->setDmaBufContent(f), std::invalid_argument);
    f = good;
    f.width = 0;
    EXPECT_THROW(gl->setDmaBufContent(f), std::invalid_argument);
    f = good;
    f.planes[0].fd = -1;
    EXPECT_THROW(gl->setDmaBufContent(f), std::invalid_argument);
    f = good;
    f.planes[0].stride = 0;
    EXPECT_THROW(gl->setDmaBufContent(f), std::invalid_argument);

    // A format the display does not list, and an fd that is no dma-buf:
    // refused with the reason, the content unchanged.
    f = good;
    f.fourcc = fourcc('Q', 'Q', 'Q', 'Q');
    try {
        gl->setDmaBufContent(f);
        ADD_FAILURE() << "an unknown fourcc was accepted";
    } catch (const std::runtime_error& e) {
        EXPECT_NE(std::string(e.what()).find("QQQQ"), std::string::npos) << e.what();
    }
    drivers::UniqueFd notADmaBuf(::open("/dev/null", O_RDONLY | O_CLOEXEC));
    ASSERT_TRUE(notADmaBuf);
    f = good;
    f.planes[0].fd = notADmaBuf.get();
    try {
        gl->setDmaBufContent(f);
        ADD_FAILURE() << "/dev/null was imported";
    } catch (const std::runtime_error& e) {
        std::printf("  /dev/null as a dma-buf: %s\n", e.what());
        EXPECT_NE(std::string(e.what()).find("eglCreateImageKHR"), std::string::npos) << e.what();
    }
    EXPECT_EQ(gl->render(size).at<cv::Vec3b>(10, 10), cv::Vec3b(10, 20, 30));
    EXPECT_EQ(gl->dmaBufImports(), 1u);
}

// The surfaceless platform on a machine with a DRM device takes the same
// buffer (Mesa picks the device itself).
TEST_F(DmaBufImportTest, SurfacelessDisplayImportsTheSameBuffer) {
    std::optional<EglContext> surfaceless;
    try {
        surfaceless.emplace(EglContext::surfaceless());
    } catch (const std::exception& e) {
        skipOrFail(std::string("no surfaceless EGL: ") + e.what());
        return;
    }
    const DmaBufSupport s = queryDmaBufSupport(*surfaceless);
    std::printf("  surfaceless (%s): %s\n", surfaceless->describe().c_str(), s.describe().c_str());
    if (!s.import) {
        skipOrFail("surfaceless: " + s.reason);
        return;
    }
    const cv::Size in(320, 180), out(400, 240);
    const cv::Mat content = makeTestContent(in);
    GbmBuffer buf = buffer(content);
    GlRenderer gl(*surfaceless);
    gl.setDmaBufContent(buf.frame());
    const cv::Point2f trap[4] = {{100, 10}, {300, 20}, {390, 230}, {10, 220}};
    const Eigen::Matrix3d H = homographyFromCorners(in, trap);
    CpuRenderer cpu;
    cpu.setContent(content);
    gl.setHomography(H);
    cpu.setHomography(H);
    const double p = psnr(gl.render(out), cpu.render(out), cv::Mat(out, CV_8UC1, cv::Scalar(255)));
    std::printf("  surfaceless dma-buf keystone vs OpenCV: PSNR whole frame %.1f dB\n", p);
    EXPECT_GE(p, 40.0);
}

#else

TEST(DmaBufImportTest, NeedsGbm) {
    if (dmaBufRequired()) FAIL() << "dma-buf import required, but this build has no GBM (KEYSTONE_KMS off)";
    GTEST_SKIP() << "built without KEYSTONE_KMS: no GBM to allocate a dma-buf with";
}

#endif  // KEYSTONE_HAVE_GBM

}  // namespace
}  // namespace keystone::gl

#endif  // KEYSTONE_HAVE_EGL
