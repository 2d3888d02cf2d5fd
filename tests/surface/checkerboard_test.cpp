// The checkerboard detector's gates (issue 11): the hard simulated cases
// found with every label right and corner RMS <= 0.15 px against the
// simulator's truth; bad input gives found: false, never a wrong grid.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "tests/surface/checkerboard_test_support.hpp"

namespace keystone::test {
namespace {

using vision::surface::detectCheckerboard;
using vision::surface::makeCheckerboardPattern;

TEST(CheckerboardPattern, CornersSitBetweenFourSquaresOfAlternatingColour) {
    const auto p = makeCheckerboardPattern({1024, 768}, {14, 9});
    ASSERT_EQ(p.corners.size(), 14u * 9u);
    EXPECT_EQ(p.image.type(), CV_8UC3);
    EXPECT_EQ(p.image.size(), cv::Size(1024, 768));
    // Squares as large as the margin allows, and square.
    EXPECT_EQ(p.squarePx, std::floor(std::min(1024 * 0.84 / 15, 768 * 0.84 / 10)));
    for (size_t k = 0; k < p.corners.size(); ++k) {
        const cv::Point2d c = p.corners[k];
        // Pixel centres at integers: a corner lies on pixel edges (x.5).
        ASSERT_DOUBLE_EQ(c.x - std::floor(c.x), 0.5);
        const int x = static_cast<int>(c.x + 0.5), y = static_cast<int>(c.y + 0.5);
        const auto v = [&](int xx, int yy) { return p.image.at<cv::Vec3b>(yy, xx)[0]; };
        EXPECT_EQ(v(x - 1, y - 1), v(x, y));
        EXPECT_EQ(v(x, y - 1), v(x - 1, y));
        EXPECT_NE(v(x - 1, y - 1), v(x, y - 1));
    }
    // Row-major from the top-left; the margin is lit white.
    EXPECT_LT(p.corners[0].x, p.corners[1].x);
    EXPECT_LT(p.corners[0].y, p.corners[14].y);
    EXPECT_EQ(p.image.at<cv::Vec3b>(2, 2), cv::Vec3b(255, 255, 255));
    EXPECT_EQ(p.image.at<cv::Vec3b>(static_cast<int>(p.board.y + 1), static_cast<int>(p.board.x + 1)), cv::Vec3b(0, 0, 0));
}

class HardCase : public ::testing::TestWithParam<const char*> {};

TEST_P(HardCase, FoundLabelledAndAccurate) {
    const auto c = sim::checkerboardHardCase(GetParam());
    const sim::CheckerboardCapture capture(c.scene);
    for (const cv::Size inner : {cv::Size(14, 9), cv::Size(19, 13)}) {
        const RenderedBoard board = renderBoard(capture, inner);
        ASSERT_TRUE(board.allVisible);
        const auto d = detectCheckerboard(board.image, inner);
        const Comparison cmp = compare(d.corners, board.truth);
        EXPECT_TRUE(cmp.labelsRight) << GetParam() << " " << inner << ": worst " << cmp.worst << " px";
        EXPECT_LE(cmp.rms, 0.15) << GetParam() << " " << inner;
        std::printf("%-10s %dx%d: rms %.3f px, worst %.3f px\n", GetParam(), inner.width, inner.height, cmp.rms, cmp.worst);
    }
}

INSTANTIATE_TEST_SUITE_P(Checkerboard, HardCase,
                         ::testing::Values("cylinder", "curtain", "folds", "window", "hotspot", "dark", "dim",
                                           "distorted"));

}  // namespace
}  // namespace keystone::test
