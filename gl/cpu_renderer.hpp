// The renderer on the CPU with OpenCV: cv::warpPerspective / cv::remap,
// bilinear, constant black border. The reference the GL renderer is tested
// against, and the fallback where there is no GPU.
#pragma once

#include <opencv2/core.hpp>

#include "gl/renderer.hpp"

namespace keystone::gl {

class CpuRenderer final : public Renderer {
public:
    std::string_view name() const override { return "cpu"; }
    void setContent(const cv::Mat& bgr) override;
    void setHomography(const Eigen::Matrix3d& H_out_in) override;
    void setMap(const cv::Mat& mapX, const cv::Mat& mapY) override;
    void setBlendMask(const cv::Mat& mask) override;
    void setGreenFrame(int px) override;
    void draw(cv::Size out) override;
    void readback(cv::Mat& bgr) override;
    void finish() override {}

private:
    cv::Mat content_;
    cv::Matx33d H_in_out_ = cv::Matx33d::eye();
    cv::Mat mapX_, mapY_;
    cv::Mat nothing_;  // 8U, 255 where the map is negative
    cv::Mat mask_;     // 8UC3, the blend mask on all three channels
    int greenPx_ = 0;
    cv::Mat frame_;
};

// Paints the green tracking frame: the outer `px` pixels of `bgr`.
void drawGreenFrame(cv::Mat& bgr, int px);

}  // namespace keystone::gl
