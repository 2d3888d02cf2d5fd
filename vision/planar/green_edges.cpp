#include "vision/planar/green_edges.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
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
    detectEdges();
    dilateEdges();
}

void GreenEdges::detectEdges() {
    // Canny as OpenCV computes it by default (3x3 Sobel, L1 magnitude,
    // non-maximum suppression in four directions, hysteresis over 8-connected
    // neighbours), written out so that a frame needs no allocation: every
    // buffer keeps its size from one frame to the next. The magnitude pass
    // is plain arithmetic the compiler vectorizes; the direction is found
    // only where the magnitude passes the low threshold (a few percent of
    // the pixels: the green frame and green content).
    const int w = chroma_.cols, h = chroma_.rows;
    magnitude_.create(h, w, CV_16SC1);
    edges_.create(h, w, CV_8UC1);
    // (Mat::setTo would allocate its scalar's buffer on every call.)
    std::fill_n(magnitude_.ptr<int16_t>(0), w, int16_t{0});
    std::fill_n(magnitude_.ptr<int16_t>(h - 1), w, int16_t{0});
    for (int y = 0; y < h; ++y) std::fill_n(edges_.ptr<uint8_t>(y), w, uint8_t{0});
    for (int y = 1; y + 1 < h; ++y) {
        const uint8_t* a = chroma_.ptr<uint8_t>(y - 1);
        const uint8_t* b = chroma_.ptr<uint8_t>(y);
        const uint8_t* c = chroma_.ptr<uint8_t>(y + 1);
        int16_t* m = magnitude_.ptr<int16_t>(y);
        m[0] = m[w - 1] = 0;
        for (int x = 1; x + 1 < w; ++x) {
            const int gx = (a[x + 1] + 2 * b[x + 1] + c[x + 1]) - (a[x - 1] + 2 * b[x - 1] + c[x - 1]);
            const int gy = (c[x - 1] + 2 * c[x] + c[x + 1]) - (a[x - 1] + 2 * a[x] + a[x + 1]);
            m[x] = static_cast<int16_t>(std::abs(gx) + std::abs(gy));
        }
    }
    stack_.clear();
    if (stack_.capacity() < static_cast<size_t>(w) * static_cast<size_t>(h))
        stack_.reserve(static_cast<size_t>(w) * static_cast<size_t>(h));
    const int low = static_cast<int>(std::floor(config_.cannyLow)), high = static_cast<int>(std::floor(config_.cannyHigh));
    for (int y = 1; y + 1 < h; ++y) {
        const int16_t* m0 = magnitude_.ptr<int16_t>(y - 1);
        const int16_t* m = magnitude_.ptr<int16_t>(y);
        const int16_t* m1 = magnitude_.ptr<int16_t>(y + 1);
        const uint8_t* a = chroma_.ptr<uint8_t>(y - 1);
        const uint8_t* b = chroma_.ptr<uint8_t>(y);
        const uint8_t* c = chroma_.ptr<uint8_t>(y + 1);
        uint8_t* e = edges_.ptr<uint8_t>(y);
        for (int x = 1; x + 1 < w; ++x) {
            const int v = m[x];
            if (v <= low) continue;
            const int gx = (a[x + 1] + 2 * b[x + 1] + c[x + 1]) - (a[x - 1] + 2 * b[x - 1] + c[x - 1]);
            const int gy = (c[x - 1] + 2 * c[x] + c[x + 1]) - (a[x - 1] + 2 * a[x] + a[x + 1]);
            // Across x, across y, or along a diagonal (tan 22.5 deg ~
            // 13573 / 32768, OpenCV's fixed-point test).
            const int ax = std::abs(gx), ys = std::abs(gy) << 15;
            const int tg22 = ax * 13573, tg67 = tg22 + (ax << 16);
            bool peak;
            if (ys < tg22) peak = v > m[x - 1] && v >= m[x + 1];
            else if (ys > tg67) peak = v > m0[x] && v >= m1[x];
            else if ((gx ^ gy) < 0) peak = v > m0[x + 1] && v >= m1[x - 1];
            else peak = v > m0[x - 1] && v >= m1[x + 1];
            if (!peak) continue;
            if (v > high) {
                e[x] = 255;
                stack_.push_back(y * w + x);
            } else {
                e[x] = 1;  // weak: an edge only when connected to a strong one
            }
        }
    }
    uint8_t* e = edges_.data;
    const int step = static_cast<int>(edges_.step[0]);
    while (!stack_.empty()) {
        const int i = stack_.back();
        stack_.pop_back();
        const int x = i % w, y = i / w;
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
                uint8_t& n = e[(y + dy) * step + x + dx];
                if (n == 1) {
                    n = 255;
                    stack_.push_back((y + dy) * w + x + dx);
                }
            }
    }
    // Weak pixels no strong one reached are not edges.
    for (int y = 0; y < h; ++y) {
        uint8_t* row = edges_.ptr<uint8_t>(y);
        for (int x = 0; x < w; ++x) row[x] = row[x] == 255 ? 255 : 0;
    }
}

void GreenEdges::dilateEdges() {
    // A square of side 2r + 1, separably: the row maximum, then the column's.
    const int r = config_.dilateRadius, w = edges_.cols, h = edges_.rows;
    if (r <= 0) {
        edges_.copyTo(dilated_);
        return;
    }
    rowMax_.create(h, w, CV_8UC1);
    dilated_.create(h, w, CV_8UC1);
    for (int y = 0; y < h; ++y) {
        const uint8_t* in = edges_.ptr<uint8_t>(y);
        uint8_t* out = rowMax_.ptr<uint8_t>(y);
        std::copy_n(in, w, out);
        for (int k = 1; k <= r; ++k) {
            for (int x = 0; x + k < w; ++x) out[x] = std::max(out[x], in[x + k]);
            for (int x = k; x < w; ++x) out[x] = std::max(out[x], in[x - k]);
        }
    }
    for (int y = 0; y < h; ++y) {
        uint8_t* out = dilated_.ptr<uint8_t>(y);
        std::copy_n(rowMax_.ptr<uint8_t>(y), w, out);
        for (int k = std::max(0, y - r); k <= std::min(h - 1, y + r); ++k) {
            if (k == y) continue;
            const uint8_t* in = rowMax_.ptr<uint8_t>(k);
            for (int x = 0; x < w; ++x) out[x] = std::max(out[x], in[x]);
        }
    }
}

}  // namespace keystone::vision
