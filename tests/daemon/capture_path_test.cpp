// The path live capture content takes to the renderer (drivers/capture_path.hpp)
// without a device: the order the paths are tried in and the reasons kept,
// the formats asked for, and a captured buffer shown by a renderer that
// cannot import it (mapped and copied, the reason kept). The paths
// themselves run against vivid and virtio-gpu in vm.boot_systemd.
#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "daemon/display.hpp"
#include "drivers/capture_path.hpp"
#include "gl/cpu_renderer.hpp"

namespace ks = keystone;
using ks::drivers::CapturePath;

namespace {

constexpr uint32_t drm(char a, char b, char c, char d) {
    return static_cast<uint32_t>(a) | (static_cast<uint32_t>(b) << 8) | (static_cast<uint32_t>(c) << 16) |
           (static_cast<uint32_t>(d) << 24);
}

ks::drivers::ContentGpu gpuImporting(std::vector<uint32_t> fourccs) {
    ks::drivers::ContentGpu g;
    g.node = "/dev/dri/card0";
    g.formatsKnown = true;
    g.fourccs = std::move(fourccs);
    return g;
}

}  // namespace

TEST(CapturePath, ExportedFirstWhenTheGpuTakesIt) {
    std::vector<CapturePath> tried;
    const auto c = ks::drivers::chooseCapturePath(gpuImporting({drm('Y', 'U', 'Y', 'V')}), [&](CapturePath p) {
        tried.push_back(p);
        return std::string();
    });
    EXPECT_EQ(c.path, CapturePath::Exported);
    EXPECT_EQ(tried, std::vector<CapturePath>{CapturePath::Exported});
    EXPECT_TRUE(c.exportedRefused.empty());
    EXPECT_TRUE(c.gpuRefused.empty());
}

TEST(CapturePath, GpuBuffersWhenTheExportIsRefused) {
    std::vector<CapturePath> tried;
    const auto c = ks::drivers::chooseCapturePath(gpuImporting({}), [&](CapturePath p) {
        tried.push_back(p);
        return p == CapturePath::Exported ? std::string("virtio_gpu refused the dma-buf vivid exported") : std::string();
    });
    EXPECT_EQ(c.path, CapturePath::GpuBuffers);
    EXPECT_EQ(tried, (std::vector<CapturePath>{CapturePath::Exported, CapturePath::GpuBuffers}));
    EXPECT_EQ(c.exportedRefused, "virtio_gpu refused the dma-buf vivid exported");
    EXPECT_TRUE(c.gpuRefused.empty());
}

TEST(CapturePath, CopyWhenBothAreRefusedWithBothReasons) {
    const auto c = ks::drivers::chooseCapturePath(gpuImporting({}), [&](CapturePath p) {
        return std::string(p == CapturePath::Exported ? "no export" : "no dma-buf queue");
    });
    EXPECT_EQ(c.path, CapturePath::Copy);
    EXPECT_EQ(c.exportedRefused, "no export");
    EXPECT_EQ(c.gpuRefused, "no dma-buf queue");
    EXPECT_EQ(ks::drivers::toString(c.path), "copy");
}

TEST(CapturePath, WithoutAGpuNothingIsTried) {
    ks::drivers::ContentGpu none;
    none.absent = "the display (headless (cpu renderer)) scans out from no GPU";
    bool tried = false;
    const auto c = ks::drivers::chooseCapturePath(none, [&](CapturePath) {
        tried = true;
        return std::string();
    });
    EXPECT_FALSE(tried);
    EXPECT_EQ(c.path, CapturePath::Copy);
    EXPECT_EQ(c.exportedRefused, none.absent);
    EXPECT_EQ(c.gpuRefused, none.absent);
}

TEST(CapturePath, FormatsTheDeviceSendsFirstAndOnlyWhatTheGpuImports) {
    const std::vector<uint32_t> readable{V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_NV12, V4L2_PIX_FMT_GREY};
    // The device sends NV12: asked for first; GREY has no DRM format.
    EXPECT_EQ(ks::drivers::dmaBufCaptureFormats(gpuImporting({drm('Y', 'U', 'Y', 'V'), drm('N', 'V', '1', '2')}),
                                                V4L2_PIX_FMT_NV12, readable),
              (std::vector<uint32_t>{V4L2_PIX_FMT_NV12, V4L2_PIX_FMT_YUYV}));
    // A GPU that imports only NV12 gets NV12 whatever the device sends.
    EXPECT_EQ(ks::drivers::dmaBufCaptureFormats(gpuImporting({drm('N', 'V', '1', '2')}), V4L2_PIX_FMT_YUYV, readable),
              std::vector<uint32_t>{V4L2_PIX_FMT_NV12});
    // Formats unknown: every readable one with a DRM format is tried.
    ks::drivers::ContentGpu unknown = gpuImporting({});
    unknown.formatsKnown = false;
    EXPECT_EQ(ks::drivers::dmaBufCaptureFormats(unknown, V4L2_PIX_FMT_MJPEG, readable),
              (std::vector<uint32_t>{V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_NV12}));
    // V4L2 names RGB by bytes, DRM by a little-endian word.
    EXPECT_EQ(ks::drivers::drmFourccOfV4l2(V4L2_PIX_FMT_XBGR32), drm('X', 'R', '2', '4'));
    EXPECT_EQ(ks::drivers::drmFourccOfV4l2(V4L2_PIX_FMT_MJPEG), 0u);
}

// A renderer without import (the CPU one) is given the captured buffer's
// pixels, fitted to the content size; the refusal is kept, later frames
// are copied without another try, and the picture is the buffer's.
TEST(CapturePath, ARendererThatCannotImportGetsThePixels) {
    auto feedback = std::make_shared<ks::drivers::CaptureFeedback>();
    cv::Mat colours(90, 160, CV_8UC3);
    cv::randu(colours, 0, 255);
    cv::resize(colours, colours, {320, 180}, 0, 0, cv::INTER_NEAREST);
    int mapped = 0;
    auto buffer = std::make_shared<ks::drivers::CapturedBuffer>();
    buffer->frame.width = 320;
    buffer->frame.height = 180;
    buffer->frame.fourcc = drm('Y', 'U', 'Y', 'V');
    buffer->feedback = feedback;
    buffer->pixels = [&] {
        ++mapped;
        return colours.clone();
    };
    ks::daemon::ProjectorFrame frame;
    frame.content = cv::Mat(360, 640, CV_8UC3, cv::Scalar::all(0));  // the black stand-in
    frame.buffer = buffer;
    frame.contentVersion = 1;
    frame.prewarp = Eigen::Matrix3d::Identity();
    frame.projectorSize = {640, 360};
    ks::gl::CpuRenderer cpu;
    uint64_t uploaded = ~uint64_t{0};
    ks::daemon::applyFrame(cpu, frame, {640, 360}, &uploaded, true);
    EXPECT_EQ(feedback->imported, 0u);
    EXPECT_EQ(feedback->copied, 1u);
    EXPECT_NE(feedback->refused.find("does not import"), std::string::npos) << feedback->refused;
    frame.contentVersion = 2;
    ks::daemon::applyFrame(cpu, frame, {640, 360}, &uploaded, false);
    EXPECT_EQ(feedback->copied, 2u);
    EXPECT_EQ(mapped, 2);
    cv::Mat out = cpu.render({640, 360}), expected;
    cv::resize(colours, expected, {640, 360}, 0, 0, cv::INTER_AREA);
    // The interior (the border fades into black over half a pixel).
    const cv::Rect inner(4, 4, 632, 352);
    EXPECT_GT(cv::PSNR(out(inner), expected(inner)), 40.0);
}
