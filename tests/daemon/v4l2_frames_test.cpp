// The V4L2 source's per-buffer work without a device: each pixel format
// against OpenCV's own conversion, torn and empty buffers skipped (never an
// exception), the driver's timestamps taken only when they are monotonic;
// and the exposure arithmetic against the projector's refresh period.
#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "drivers/camera_controls.hpp"
#include "drivers/v4l2_frames.hpp"

namespace keystone::drivers {
namespace {

cv::Mat testImage(int w, int h) {
    cv::Mat img(h, w, CV_8UC3);
    cv::randu(img, 0, 255);
    cv::GaussianBlur(img, img, cv::Size(5, 5), 0);
    return img;
}

TEST(V4l2Frames, ZeroLengthMjpegIsSkippedNotThrown) {
    // Issue: imdecode threw on an empty payload before the buffer went
    // back, and the daemon tore the camera down.
    std::vector<uint8_t> buffer(640 * 480 * 2, 0);
    cv::Mat out;
    BufferResult r = BufferResult::Converted;
    EXPECT_NO_THROW(r = convertBuffer(V4L2_PIX_FMT_MJPEG, buffer.data(), 0, buffer.size(), 640, 480, 0, &out));
    EXPECT_EQ(r, BufferResult::Empty);
    EXPECT_TRUE(out.empty());
    // Garbage and a truncated JPEG: undecodable, not thrown.
    std::vector<uint8_t> jpeg;
    cv::imencode(".jpg", testImage(64, 48), jpeg);
    EXPECT_EQ(convertBuffer(V4L2_PIX_FMT_MJPEG, buffer.data(), 100, buffer.size(), 64, 48, 0, &out),
              BufferResult::Undecodable);
    EXPECT_EQ(convertBuffer(V4L2_PIX_FMT_MJPEG, jpeg.data(), 10, jpeg.size(), 64, 48, 0, &out),
              BufferResult::Undecodable);
    EXPECT_EQ(convertBuffer(V4L2_PIX_FMT_MJPEG, jpeg.data(), jpeg.size(), jpeg.size(), 64, 48, 0, &out),
              BufferResult::Converted);
    EXPECT_EQ(out.size(), cv::Size(64, 48));
    // A payload larger than the buffer is a driver bug, not a read past it.
    EXPECT_EQ(convertBuffer(V4L2_PIX_FMT_MJPEG, jpeg.data(), jpeg.size() + 1, jpeg.size(), 64, 48, 0, &out),
              BufferResult::Short);
}

TEST(V4l2Frames, Nv12WithPaddedLinesMatchesOpenCv) {
    const int w = 64, h = 48, bpl = 80;
    cv::Mat bgr = testImage(w, h), i420;
    cv::cvtColor(bgr, i420, cv::COLOR_BGR2YUV_I420);
    // I420 to NV12 with padding: Y rows, then interleaved U V rows.
    std::vector<uint8_t> buf(static_cast<size_t>(bpl) * h * 3 / 2, 0xee);
    for (int y = 0; y < h; ++y) std::copy_n(i420.ptr(y), w, &buf[static_cast<size_t>(y * bpl)]);
    const uint8_t* u = i420.ptr(h);
    const uint8_t* v = u + (w / 2) * (h / 2);
    for (int y = 0; y < h / 2; ++y)
        for (int x = 0; x < w / 2; ++x) {
            buf[static_cast<size_t>((h + y) * bpl + 2 * x)] = u[y * (w / 2) + x];
            buf[static_cast<size_t>((h + y) * bpl + 2 * x + 1)] = v[y * (w / 2) + x];
        }
    cv::Mat reference, out;
    cv::cvtColor(i420, reference, cv::COLOR_YUV2BGR_I420);
    ASSERT_EQ(convertBuffer(V4L2_PIX_FMT_NV12, buf.data(), buf.size(), buf.size(), w, h, bpl, &out),
              BufferResult::Converted);
    EXPECT_EQ(cv::norm(out, reference, cv::NORM_INF), 0);
    // One line short: torn.
    EXPECT_EQ(convertBuffer(V4L2_PIX_FMT_NV12, buf.data(), buf.size() - bpl, buf.size(), w, h, bpl, &out),
              BufferResult::Short);
}

TEST(V4l2Frames, GreyAndYuyvMatchOpenCv) {
    const int w = 32, h = 24;
    cv::Mat grey(h, w, CV_8UC1);
    cv::randu(grey, 0, 255);
    cv::Mat out, reference;
    ASSERT_EQ(convertBuffer(V4L2_PIX_FMT_GREY, grey.data, 0, grey.total(), w, h, w, &out), BufferResult::Converted);
    cv::cvtColor(grey, reference, cv::COLOR_GRAY2BGR);
    EXPECT_EQ(cv::norm(out, reference, cv::NORM_INF), 0);
    cv::Mat yuyv(h, w, CV_8UC2);
    cv::randu(yuyv, 0, 255);
    ASSERT_EQ(convertBuffer(V4L2_PIX_FMT_YUYV, yuyv.data, yuyv.total() * 2, yuyv.total() * 2, w, h, w * 2, &out),
              BufferResult::Converted);
    cv::cvtColor(yuyv, reference, cv::COLOR_YUV2BGR_YUYV);
    EXPECT_EQ(cv::norm(out, reference, cv::NORM_INF), 0);
    EXPECT_EQ(convertBuffer(V4L2_PIX_FMT_YUYV, yuyv.data, 10, yuyv.total() * 2, w, h, w * 2, &out),
              BufferResult::Short);
}

TEST(V4l2Frames, FormatsAndNames) {
    EXPECT_EQ(v4l2Formats("auto"),
              (std::vector<uint32_t>{V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_NV12, V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_MJPEG}));
    EXPECT_EQ(v4l2Formats("grey"), std::vector<uint32_t>{V4L2_PIX_FMT_GREY});
    EXPECT_TRUE(v4l2Formats("rgb").empty());
    EXPECT_EQ(v4l2FormatName(V4L2_PIX_FMT_NV12), "nv12");
    EXPECT_EQ(minBytesPerLine(V4L2_PIX_FMT_YUYV, 640), 1280);
}

TEST(V4l2Frames, DriverTimestampOnlyWhenMonotonic) {
    bool fromDriver = false;
    EXPECT_DOUBLE_EQ(v4l2BufferSeconds(V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, 12, 500000, 99.0, &fromDriver), 12.5);
    EXPECT_TRUE(fromDriver);
    // Copied from an output buffer, or unknown: the time of receipt.
    EXPECT_DOUBLE_EQ(v4l2BufferSeconds(V4L2_BUF_FLAG_TIMESTAMP_COPY, 12, 500000, 99.0, &fromDriver), 99.0);
    EXPECT_FALSE(fromDriver);
    EXPECT_DOUBLE_EQ(v4l2BufferSeconds(V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN, 12, 0, 99.0, &fromDriver), 99.0);
    EXPECT_DOUBLE_EQ(v4l2BufferSeconds(V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, 0, 0, 99.0, &fromDriver), 99.0);
    EXPECT_FALSE(fromDriver);
}

TEST(CameraControls, ExposureIsAWholeNumberOfProjectorPeriods) {
    // V4L2 units (100 us), a 60 Hz projector, a 30 fps camera: the wanted
    // 20 ms becomes one period (16.7 ms), 30 ms two (33.3 ms, but the
    // frame period of 33.3 ms allows exactly two).
    ExposureChoice e = exposureForProjector(0.020, 60, 1.0 / 30, 100e-6, 1, 5000, 1);
    EXPECT_EQ(e.periods, 1);
    EXPECT_EQ(e.units, 167);
    EXPECT_NEAR(e.seconds, 1.0 / 60, 50e-6);
    e = exposureForProjector(0.030, 60, 1.0 / 30, 100e-6, 1, 5000, 1);
    EXPECT_EQ(e.periods, 2);
    EXPECT_EQ(e.units, 333);
    // Longer than the frame allows: as many whole periods as fit.
    e = exposureForProjector(0.100, 60, 1.0 / 30, 100e-6, 1, 5000, 1);
    EXPECT_EQ(e.periods, 2);
    // Microseconds (libcamera), a 120 Hz DLP: within half a unit of n periods.
    e = exposureForProjector(0.004, 120, 1.0 / 30, 1e-6, 10, 66000, 1);
    EXPECT_EQ(e.periods, 1);
    EXPECT_EQ(e.units, 8333);
    // Too short for one period at the control's maximum: the nearest, unmatched.
    e = exposureForProjector(0.010, 60, 0, 100e-6, 1, 100, 1);
    EXPECT_EQ(e.periods, 0);
    EXPECT_EQ(e.units, 100);
    // No projector rate: the wanted exposure on the control's step.
    e = exposureForProjector(0.0123, 0, 0, 100e-6, 3, 2047, 4);
    EXPECT_EQ(e.periods, 0);
    EXPECT_EQ(e.units, 123);
}

TEST(CameraControls, KeysAsV4l2CtlPrintsThem) {
    EXPECT_EQ(controlKey("Exposure Time, Absolute"), "exposure_time_absolute");
    EXPECT_EQ(controlKey("Auto Exposure"), "auto_exposure");
    EXPECT_EQ(controlKey("White Balance, Automatic"), "white_balance_automatic");
    EXPECT_EQ(controlKey("Power Line Frequency"), "power_line_frequency");
    EXPECT_EQ(controlKey("  Gain (dB) "), "gain_db");
}

}  // namespace
}  // namespace keystone::drivers
