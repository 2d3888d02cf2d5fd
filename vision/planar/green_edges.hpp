// The green-frame edge map: Canny over the frame's green chroma, so that
// edges of the wall (door edges, picture frames, texture) which have no
// green excess never reach the detector or the particle filter. Computed
// without allocation once the buffers have their size (the first frame).
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "vision/planar/particle_filter.hpp"

namespace keystone::vision {

struct EdgeConfig {
    // Work at half resolution above this camera width, when the green frame
    // is still `minFramePx` wide there: the filter's edge test needs only a
    // coarse map, the sub-pixel refinement reads the full-resolution frame,
    // but a thin frame halved would merge into its neighbours or vanish.
    int halfResolutionAbove = 400;
    double minFramePx = 3.0;
    double cannyLow = 30;
    double cannyHigh = 80;
    int dilateRadius = 1;  // tolerance of the filter's edge test, edge-map pixels
};

class GreenEdges {
public:
    explicit GreenEdges(EdgeConfig config = {}) : config_(config) {}

    // The green frame's expected width in camera pixels (from the
    // calibration and the configured width); decides the resolution.
    void setFrameWidth(double cameraPx) { frameWidthPx_ = cameraPx; }
    double frameWidth() const { return frameWidthPx_; }

    // Computes chroma, edges and the dilated edges of a BGR8 frame.
    void compute(const cv::Mat& bgr);

    // Green excess G - max(R, B), 8-bit, at scale() times the camera size.
    const cv::Mat& chroma() const { return chroma_; }
    const cv::Mat& edges() const { return edges_; }
    const cv::Mat& dilated() const { return dilated_; }
    double scale() const { return scale_; }
    EdgeMapView dilatedView() const {
        return {dilated_.data, dilated_.cols, dilated_.rows, static_cast<int>(dilated_.step[0]), scale_};
    }

private:
    void detectEdges();
    void dilateEdges();

    EdgeConfig config_;
    double scale_ = 1.0;
    double frameWidthPx_ = 1e9;
    cv::Mat chroma_, edges_, dilated_, magnitude_, rowMax_;
    std::vector<int> stack_;
};

}  // namespace keystone::vision
