#include "gl/test_pattern.hpp"

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

namespace keystone::gl {
namespace {

// Fills columns [x0, x1) x rows [y0, y1) with a BGR colour.
void fill(cv::Mat& img, int x0, int x1, int y0, int y1, const cv::Scalar& bgr) {
    if (x1 > x0 && y1 > y0) img(cv::Rect(x0, y0, x1 - x0, y1 - y0)).setTo(bgr);
}

// Column edge i of n equal divisions of `width`, rounded so the bars tile it.
int edge(int width, int i, int n) { return static_cast<int>((static_cast<long>(width) * i + n / 2) / n); }

cv::Mat colourBars(cv::Size size) {
    cv::Mat img(size, CV_8UC3, cv::Scalar::all(0));
    const int w = size.width, h = size.height;
    const int yBars = h * 2 / 3, yCastle = h * 3 / 4;
    const double v = 191;  // 75 % of full scale
    // BGR, left to right: grey, yellow, cyan, green, magenta, red, blue.
    const cv::Scalar bars[7] = {{v, v, v}, {0, v, v}, {v, v, 0}, {0, v, 0}, {v, 0, v}, {0, 0, v}, {v, 0, 0}};
    // The reversed-order castellations under them: blue, black, magenta,
    // black, cyan, black, grey.
    const cv::Scalar castles[7] = {bars[6], {0, 0, 0}, bars[4], {0, 0, 0}, bars[2], {0, 0, 0}, bars[0]};
    for (int i = 0; i < 7; ++i) {
        fill(img, edge(w, i, 7), edge(w, i + 1, 7), 0, yBars, bars[i]);
        fill(img, edge(w, i, 7), edge(w, i + 1, 7), yBars, yCastle, castles[i]);
    }
    // Bottom row: -I, 100 % white, +Q, black in the first five sevenths
    // (each 5/4 of a bar), then the pluge. Full-range RGB cannot go below
    // black, so the pluge steps are black, +4 % and +8 % to stay visible.
    const cv::Scalar bottom[4] = {{76, 33, 0}, {255, 255, 255}, {106, 0, 50}, {0, 0, 0}};
    for (int i = 0; i < 4; ++i) fill(img, edge(w, i * 5, 28), edge(w, (i + 1) * 5, 28), yCastle, h, bottom[i]);
    const int plugeX0 = edge(w, 5, 7), plugeX1 = edge(w, 6, 7);
    for (int i = 0; i < 3; ++i)
        fill(img, plugeX0 + (plugeX1 - plugeX0) * i / 3, plugeX0 + (plugeX1 - plugeX0) * (i + 1) / 3, yCastle, h,
             cv::Scalar::all(10.0 * i));
    return img;
}

}  // namespace

TestPattern parseTestPattern(std::string_view name) {
    if (name == "bars") return TestPattern::ColourBars;
    if (name == "grid") return TestPattern::Grid;
    if (name == "crosses") return TestPattern::Crosses;
    if (name == "checkerboard") return TestPattern::Checkerboard;
    if (name == "solid") return TestPattern::Solid;
    throw std::invalid_argument("unknown test pattern '" + std::string(name) +
                                "' (expected bars, grid, crosses, checkerboard or solid)");
}

cv::Mat makeTestPattern(TestPattern pattern, cv::Size size, const PatternOptions& options) {
    if (size.width <= 0 || size.height <= 0) throw std::invalid_argument("test pattern size must be positive");
    const int spacing = options.spacing > 0 ? options.spacing : std::max(2, std::max(size.width, size.height) / 16);
    cv::Mat img(size, CV_8UC3, cv::Scalar::all(0));
    switch (pattern) {
    case TestPattern::ColourBars: return colourBars(size);
    case TestPattern::Solid: img.setTo(options.colour); break;
    case TestPattern::Grid:
        // Lines at multiples of the spacing plus the last row and column, so
        // the image's edges are always marked.
        for (int x = 0; x < size.width; x += spacing) img.col(x).setTo(options.colour);
        for (int y = 0; y < size.height; y += spacing) img.row(y).setTo(options.colour);
        img.col(size.width - 1).setTo(options.colour);
        img.row(size.height - 1).setTo(options.colour);
        break;
    case TestPattern::Crosses: {
        const int arm = std::max(1, spacing / 4);
        for (int y = spacing / 2; y < size.height; y += spacing)
            for (int x = spacing / 2; x < size.width; x += spacing) {
                cv::line(img, {x - arm, y}, {x + arm, y}, options.colour);
                cv::line(img, {x, y - arm}, {x, y + arm}, options.colour);
            }
        break;
    }
    case TestPattern::Checkerboard:
        for (int y = 0; y < size.height; y += spacing)
            for (int x = 0; x < size.width; x += spacing)
                if (((x / spacing) + (y / spacing)) % 2 == 1)
                    fill(img, x, std::min(x + spacing, size.width), y, std::min(y + spacing, size.height),
                         cv::Scalar::all(255));
        break;
    }
    return img;
}

}  // namespace keystone::gl
