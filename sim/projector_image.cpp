#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "sim/rig.hpp"

namespace keystone::sim {

cv::Mat composeProjectorImage(const cv::Mat& content, int projectorWidth, int projectorHeight, int greenFramePx,
                              const std::optional<Eigen::Matrix3d>& prewarp) {
    if (content.empty() || content.type() != CV_8UC3)
        throw std::invalid_argument("composeProjectorImage needs 8-bit BGR content");
    if (projectorWidth <= 0 || projectorHeight <= 0 || greenFramePx < 0 || 2 * greenFramePx >= projectorWidth ||
        2 * greenFramePx >= projectorHeight)
        throw std::invalid_argument("composeProjectorImage: bad projector size or green frame width");

    Eigen::Matrix3d H;
    if (prewarp) {
        H = *prewarp;
    } else {
        // The largest aspect-preserving fit inside the frame, centred. In the
        // pixel-centre convention the content spans [-0.5, w - 0.5] and the
        // inside of the frame [g - 0.5, W - g - 0.5]; map edges to edges.
        const double innerW = projectorWidth - 2.0 * greenFramePx, innerH = projectorHeight - 2.0 * greenFramePx;
        const double s = std::min(innerW / content.cols, innerH / content.rows);
        const double left = greenFramePx - 0.5 + 0.5 * (innerW - s * content.cols);
        const double top = greenFramePx - 0.5 + 0.5 * (innerH - s * content.rows);
        H << s, 0, left + 0.5 * s, 0, s, top + 0.5 * s, 0, 0, 1;
    }
    cv::Mat M(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) M.at<double>(r, c) = H(r, c);

    // warpPerspective takes M as source -> destination (content -> projector)
    // and samples with OpenCV's integer pixel centres, as CONVENTIONS.md.
    cv::Mat out(projectorHeight, projectorWidth, CV_8UC3, cv::Scalar::all(0));
    cv::warpPerspective(content, out, M, out.size(), cv::INTER_LINEAR, cv::BORDER_TRANSPARENT);

    const cv::Scalar green(0, 255, 0);
    const int g = greenFramePx;
    if (g > 0) {
        out(cv::Rect(0, 0, projectorWidth, g)).setTo(green);
        out(cv::Rect(0, projectorHeight - g, projectorWidth, g)).setTo(green);
        out(cv::Rect(0, 0, g, projectorHeight)).setTo(green);
        out(cv::Rect(projectorWidth - g, 0, g, projectorHeight)).setTo(green);
    }
    return out;
}

}  // namespace keystone::sim
