#include "gl/cpu_renderer.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace keystone::gl {

void CpuRenderer::setContent(const cv::Mat& bgr) { content_ = detail::contentToBgr8(bgr); }

void CpuRenderer::setHomography(const Eigen::Matrix3d& H_out_in) {
    // warpPerspective samples the source at M p for each destination pixel p
    // when given WARP_INVERSE_MAP, so hand it H_in_out; inverting here in
    // double keeps both renderers on the same inverse.
    const Eigen::Matrix3d H_in_out = H_out_in.inverse();
    if (!H_in_out.allFinite()) throw std::invalid_argument("homography is singular");
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) H_in_out_(r, c) = H_in_out(r, c);
    mapX_.release();
    mapY_.release();
    nothing_.release();
}

void CpuRenderer::setMap(const cv::Mat& mapX, const cv::Mat& mapY) {
    detail::checkMap(mapX, mapY);
    mapX_ = mapX.clone();
    mapY_ = mapY.clone();
    // cv::remap would still blend border pixels into positions just below
    // zero; the contract says negative means nothing at all.
    cv::Mat negX = mapX_ < 0.0f, negY = mapY_ < 0.0f;
    cv::bitwise_or(negX, negY, nothing_);
}

void CpuRenderer::setBlendMask(const cv::Mat& mask) {
    const cv::Mat m8 = detail::blendMaskTo8U(mask);
    if (m8.empty()) {
        mask_.release();
        return;
    }
    cv::merge(std::vector<cv::Mat>{m8, m8, m8}, mask_);
}

void CpuRenderer::setGreenFrame(int px) { greenPx_ = std::max(px, 0); }

void CpuRenderer::draw(cv::Size out) {
    if (out.width <= 0 || out.height <= 0) throw std::invalid_argument("output size must be positive");
    if (!mapX_.empty()) detail::checkOutputSize("the map", mapX_.size(), out);
    if (!mask_.empty()) detail::checkOutputSize("the blend mask", mask_.size(), out);

    if (content_.empty()) {
        frame_.create(out, CV_8UC3);
        frame_.setTo(cv::Scalar::all(0));
    } else if (!mapX_.empty()) {
        cv::remap(content_, frame_, mapX_, mapY_, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
        frame_.setTo(cv::Scalar::all(0), nothing_);
    } else {
        cv::warpPerspective(content_, frame_, cv::Mat(H_in_out_), out, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                            cv::BORDER_CONSTANT, cv::Scalar::all(0));
    }
    // round(c m / 255), as the GPU's unorm arithmetic gives.
    if (!mask_.empty()) cv::multiply(frame_, mask_, frame_, 1.0 / 255.0);
    drawGreenFrame(frame_, greenPx_);
}

void CpuRenderer::readback(cv::Mat& bgr) {
    if (frame_.empty()) throw std::logic_error("readback() before draw()");
    frame_.copyTo(bgr);
}

void drawGreenFrame(cv::Mat& bgr, int px) {
    if (px <= 0) return;
    const cv::Scalar green(0, 255, 0);
    const int w = bgr.cols, h = bgr.rows;
    const int pxX = std::min(px, w), pxY = std::min(px, h);
    bgr(cv::Rect(0, 0, w, pxY)).setTo(green);
    bgr(cv::Rect(0, h - pxY, w, pxY)).setTo(green);
    bgr(cv::Rect(0, 0, pxX, h)).setTo(green);
    bgr(cv::Rect(w - pxX, 0, pxX, h)).setTo(green);
}

}  // namespace keystone::gl
