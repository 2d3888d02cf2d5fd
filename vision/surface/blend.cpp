#include "vision/surface/blend.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace keystone::vision::surface {

namespace {

// Bilinear lookup in a CV_32F image, 0 outside.
float sample(const cv::Mat& m, const Eigen::Vector2d& c) {
    const double x = c.x(), y = c.y();
    if (!(x >= 0 && y >= 0 && x <= m.cols - 1 && y <= m.rows - 1)) return 0;
    const int x0 = std::min(static_cast<int>(x), m.cols - 2 < 0 ? 0 : m.cols - 2);
    const int y0 = std::min(static_cast<int>(y), m.rows - 2 < 0 ? 0 : m.rows - 2);
    const int x1 = std::min(x0 + 1, m.cols - 1), y1 = std::min(y0 + 1, m.rows - 1);
    const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
    const float a = m.at<float>(y0, x0), b = m.at<float>(y0, x1), c0 = m.at<float>(y1, x0), d = m.at<float>(y1, x1);
    return (a * (1 - fx) + b * fx) * (1 - fy) + (c0 * (1 - fx) + d * fx) * fy;
}

}  // namespace

std::vector<std::vector<Eigen::Vector2d>> coverageOutlines(const std::vector<SurfaceMapping>& mappings) {
    std::vector<std::vector<Eigen::Vector2d>> out;
    for (const auto& m : mappings) out.push_back(cameraOutline(m));
    return out;
}

std::vector<cv::Mat> makeBlendMasks(const std::vector<SurfaceMapping>& mappings, const std::vector<cv::Size>& projectors,
                                    cv::Size camera, double gamma) {
    if (mappings.size() != projectors.size()) throw std::invalid_argument("blend masks: one projector size per mapping");
    if (camera.width <= 0 || camera.height <= 0 || !(gamma > 0)) throw std::invalid_argument("blend masks: bad camera size or gamma");
    // Distance to the edge of each coverage, camera px (0 outside).
    std::vector<cv::Mat> distance;
    for (const auto& outline : coverageOutlines(mappings)) {
        cv::Mat mask = cv::Mat::zeros(camera, CV_8U);
        std::vector<cv::Point> pts;
        constexpr int kShift = 4;
        for (const auto& p : outline)
            pts.emplace_back(static_cast<int>(std::lround(p.x() * (1 << kShift))), static_cast<int>(std::lround(p.y() * (1 << kShift))));
        cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{pts}, 255, cv::LINE_8, kShift);
        cv::Mat d;
        cv::distanceTransform(mask, d, cv::DIST_L2, cv::DIST_MASK_PRECISE);
        distance.push_back(d);
    }
    std::vector<cv::Mat> masks;
    for (size_t i = 0; i < mappings.size(); ++i) {
        const SurfaceMapping& m = mappings[i];
        Eigen::Vector2d lo = m.projectorCorners[0], hi = lo;
        for (const auto& p : m.projectorCorners) {
            lo = lo.cwiseMin(p);
            hi = hi.cwiseMax(p);
        }
        cv::Mat out = cv::Mat::zeros(projectors[i], CV_32F);
        for (int y = std::max(0, static_cast<int>(std::ceil(lo.y()))); y <= std::min(out.rows - 1, static_cast<int>(hi.y())); ++y) {
            float* row = out.ptr<float>(y);
            for (int x = std::max(0, static_cast<int>(std::ceil(lo.x()))); x <= std::min(out.cols - 1, static_cast<int>(hi.x())); ++x) {
                const Eigen::Vector2d c = m.camFromProj(Eigen::Vector2d(x, y));
                const float own = sample(distance[i], c);
                if (own <= 0) continue;
                float sum = 0;
                for (const auto& d : distance) sum += sample(d, c);
                row[x] = static_cast<float>(std::pow(own / sum, 1.0 / gamma));
            }
        }
        masks.push_back(out);
    }
    return masks;
}

}  // namespace keystone::vision::surface
