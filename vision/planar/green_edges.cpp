#include "vision/planar/green_edges.hpp"

#include <algorithm>
#include <opencv2/imgproc.hpp>

namespace keystone::vision {

void GreenEdges::compute(const cv::Mat& bgr) {
    CV_Assert(bgr.type() == CV_8UC3);
    const bool half = bgr.cols > config_.halfResolutionAbove && 0.5 * frameWidthPx_ >= config_.minFramePx;
    scale_ = half ? 0.5 : 1.0;
    const int w = half ? bgr.cols / 2 : bgr.cols, h = half ? bgr.rows / 2 : bgr.rows;
    chroma_.create(h, w, CV_8UC1);
    for (int y = 0; y < h; ++y) {
        uint8_t* out = chroma_.ptr<uint8_t>(y);
        if (half) {
            // 2x2 box average then chroma: the half-resolution pixel centre
            // sits at 2x + 0.5 in the full image, matching scale 0.5 with
            // pixel centres at integers (x_half = 0.5 (x + 0.5) - 0.5).
            const uint8_t* r0 = bgr.ptr<uint8_t>(2 * y);
            const uint8_t* r1 = bgr.ptr<uint8_t>(2 * y + 1);
            for (int x = 0; x < w; ++x) {
                const int i = 6 * x;
                const int b = r0[i] + r0[i + 3] + r1[i] + r1[i + 3];
                const int g = r0[i + 1] + r0[i + 4] + r1[i + 1] + r1[i + 4];
                const int r = r0[i + 2] + r0[i + 5] + r1[i + 2] + r1[i + 5];
                out[x] = static_cast<uint8_t>(std::max(0, g - std::max(r, b)) >> 2);
            }
        } else {
            const uint8_t* row = bgr.ptr<uint8_t>(y);
            for (int x = 0; x < w; ++x) {
                const int i = 3 * x;
                out[x] = static_cast<uint8_t>(std::max(0, row[i + 1] - std::max(row[i], row[i + 2])));
            }
        }
    }
    cv::Canny(chroma_, edges_, config_.cannyLow, config_.cannyHigh);
    if (config_.dilateRadius > 0) {
        if (kernel_.empty())
            kernel_ = cv::getStructuringElement(cv::MORPH_RECT,
                                                cv::Size(2 * config_.dilateRadius + 1, 2 * config_.dilateRadius + 1));
        cv::dilate(edges_, dilated_, kernel_);
    } else {
        edges_.copyTo(dilated_);
    }
}

}  // namespace keystone::vision
