#include "drivers/v4l2_frames.hpp"

#include <linux/videodev2.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace keystone::drivers {

std::vector<uint32_t> v4l2Formats(const std::string& pixelFormat) {
    if (pixelFormat == "yuyv") return {V4L2_PIX_FMT_YUYV};
    if (pixelFormat == "nv12") return {V4L2_PIX_FMT_NV12};
    if (pixelFormat == "grey") return {V4L2_PIX_FMT_GREY};
    if (pixelFormat == "mjpeg") return {V4L2_PIX_FMT_MJPEG};
    if (pixelFormat == "auto") return {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_NV12, V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_MJPEG};
    return {};
}

std::string v4l2FormatName(uint32_t fourcc) {
    switch (fourcc) {
        case V4L2_PIX_FMT_YUYV: return "yuyv";
        case V4L2_PIX_FMT_NV12: return "nv12";
        case V4L2_PIX_FMT_GREY: return "grey";
        case V4L2_PIX_FMT_MJPEG: return "mjpeg";
        default: return {};
    }
}

int minBytesPerLine(uint32_t fourcc, int width) {
    switch (fourcc) {
        case V4L2_PIX_FMT_YUYV: return width * 2;
        case V4L2_PIX_FMT_NV12:
        case V4L2_PIX_FMT_GREY: return width;
        default: return 0;
    }
}

BufferResult convertBuffer(uint32_t fourcc, const uint8_t* data, size_t bytesUsed, size_t length, int width,
                           int height, int bytesPerLine, cv::Mat* out) {
    out->release();
    auto* pixels = const_cast<uint8_t*>(data);  // cv::Mat headers take non-const; nothing writes through them
    const auto bpl = static_cast<size_t>(bytesPerLine);
    const auto rows = static_cast<size_t>(height);
    if (fourcc == V4L2_PIX_FMT_MJPEG) {
        // An empty payload happens (a USB camera dropping a frame): it is
        // a frame to skip, and imdecode would throw on it.
        if (bytesUsed == 0) return BufferResult::Empty;
        if (bytesUsed > length) return BufferResult::Short;
        const cv::Mat jpeg(1, static_cast<int>(bytesUsed), CV_8U, pixels);
        try {
            *out = cv::imdecode(jpeg, cv::IMREAD_COLOR);
        } catch (const cv::Exception&) {
            out->release();
        }
        if (out->empty()) return BufferResult::Undecodable;
        return BufferResult::Converted;
    }
    size_t need = bpl * rows;
    if (fourcc == V4L2_PIX_FMT_NV12) need += bpl * ((rows + 1) / 2);
    // bytesused 0 on an uncompressed format: the driver did not say, the
    // buffer is whole (V4L2 leaves it to drivers; older ones report 0).
    const size_t have = bytesUsed == 0 ? length : bytesUsed;
    if (have < need || length < need) return BufferResult::Short;
    switch (fourcc) {
        case V4L2_PIX_FMT_YUYV:
            cv::cvtColor(cv::Mat(height, width, CV_8UC2, pixels, bpl), *out, cv::COLOR_YUV2BGR_YUYV);
            break;
        case V4L2_PIX_FMT_NV12: {
            // The chroma plane follows the luma plane at the same stride.
            const cv::Mat y(height, width, CV_8UC1, pixels, bpl);
            const cv::Mat uv(height / 2, width / 2, CV_8UC2, pixels + bpl * rows, bpl);
            cv::cvtColorTwoPlane(y, uv, *out, cv::COLOR_YUV2BGR_NV12);
            break;
        }
        case V4L2_PIX_FMT_GREY:
            cv::cvtColor(cv::Mat(height, width, CV_8UC1, pixels, bpl), *out, cv::COLOR_GRAY2BGR);
            break;
        default: return BufferResult::Undecodable;
    }
    return BufferResult::Converted;
}

double v4l2BufferSeconds(uint32_t flags, int64_t tvSec, int64_t tvUsec, double receivedSeconds, bool* fromDriver) {
    const bool monotonic = (flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
    const bool set = tvSec != 0 || tvUsec != 0;
    *fromDriver = monotonic && set;
    if (!*fromDriver) return receivedSeconds;
    return static_cast<double>(tvSec) + static_cast<double>(tvUsec) * 1e-6;
}

}  // namespace keystone::drivers
