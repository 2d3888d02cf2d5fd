#include "vision/surface/display_area.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace keystone::vision::surface {

cv::Rect2d largestAspectRect(const std::vector<std::vector<Eigen::Vector2d>>& polygons, double aspect,
                             double cellPx) {
    if (!(aspect > 0) || !(cellPx > 0)) return {};
    // Work in (x, a y): rectangles of the aspect are squares there.
    Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
    for (const auto& poly : polygons)
        for (const auto& p : poly) {
            lo = lo.cwiseMin(Eigen::Vector2d(p.x(), aspect * p.y()));
            hi = hi.cwiseMax(Eigen::Vector2d(p.x(), aspect * p.y()));
        }
    if (!(hi.x() > lo.x()) || !(hi.y() > lo.y())) return {};
    // One spare cell around, so the erosion sees outside at the borders.
    const Eigen::Vector2d origin = lo - Eigen::Vector2d(cellPx, cellPx);
    const int cols = static_cast<int>(std::ceil((hi.x() - origin.x()) / cellPx)) + 2;
    const int rows = static_cast<int>(std::ceil((hi.y() - origin.y()) / cellPx)) + 2;
    cv::Mat mask = cv::Mat::zeros(rows, cols, CV_8U);
    // Cell (c, r) spans [origin + c cellPx, origin + (c + 1) cellPx]; its
    // centre is mask pixel (c, r). fillPoly with 8 fractional bits.
    constexpr int kShift = 8;
    for (const auto& poly : polygons) {
        std::vector<cv::Point> pts;
        pts.reserve(poly.size());
        for (const auto& p : poly) {
            const double mx = (p.x() - origin.x()) / cellPx - 0.5, my = (aspect * p.y() - origin.y()) / cellPx - 0.5;
            pts.emplace_back(static_cast<int>(std::lround(mx * (1 << kShift))),
                             static_cast<int>(std::lround(my * (1 << kShift))));
        }
        if (pts.size() >= 3) cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{pts}, 255, cv::LINE_8, kShift);
    }
    cv::erode(mask, mask, cv::Mat(), cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, 0);

    // Largest square of set cells ending at (c, r).
    std::vector<int> prev(static_cast<size_t>(cols) + 1, 0), cur(static_cast<size_t>(cols) + 1, 0);
    int best = 0, bestC = 0, bestR = 0;
    for (int r = 0; r < rows; ++r) {
        const uint8_t* m = mask.ptr<uint8_t>(r);
        cur[0] = 0;
        for (int c = 0; c < cols; ++c) {
            const size_t i = static_cast<size_t>(c) + 1;
            cur[i] = m[c] ? 1 + std::min({prev[i], cur[i - 1], prev[i - 1]}) : 0;
            if (cur[i] > best) {
                best = cur[i];
                bestC = c;
                bestR = r;
            }
        }
        std::swap(prev, cur);
    }
    if (best == 0) return {};
    const double side = best * cellPx;
    const double x0 = origin.x() + (bestC - best + 1) * cellPx, y0 = origin.y() + (bestR - best + 1) * cellPx;
    return cv::Rect2d(x0, y0 / aspect, side, side / aspect);
}

Similarity Similarity::fill(const cv::Rect2d& rect, cv::Size content) {
    Similarity s;
    s.scale = rect.width / content.width;
    s.offset = Eigen::Vector2d(rect.x, rect.y);
    return s;
}

}  // namespace keystone::vision::surface
