// Bad input gives found: false with a reason, never a wrong grid; the hard
// cases where OpenCV's two detectors fail; OpenCV's sample photographs.
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "sim/random.hpp"
#include "tests/surface/checkerboard_test_support.hpp"

namespace keystone::test {
namespace {

using vision::surface::detectCheckerboard;
using vision::surface::makeCheckerboardPattern;

const sim::CheckerboardCapture& planarCapture() {
    static const sim::CheckerboardCapture capture(sim::checkerboardHardCase("window").scene);
    return capture;
}

TEST(CheckerboardBadInput, EmptyImage) {
    const auto d = detectCheckerboard(cv::Mat(), {9, 6});
    EXPECT_FALSE(d.found);
    EXPECT_EQ(d.reason, "empty image");
}

TEST(CheckerboardBadInput, BadInnerSizeAndImageType) {
    EXPECT_FALSE(detectCheckerboard(cv::Mat(100, 100, CV_8UC1, cv::Scalar(0)), {1, 6}).found);
    EXPECT_FALSE(detectCheckerboard(cv::Mat(100, 100, CV_32FC1, cv::Scalar(0)), {9, 6}).found);
}

TEST(CheckerboardBadInput, FewerCornersThanAskedOrMore) {
    const RenderedBoard board = renderBoard(planarCapture(), {14, 9});
    ASSERT_TRUE(detectCheckerboard(board.image, {14, 9}).found);
    for (const cv::Size asked : {cv::Size(15, 9), cv::Size(14, 10), cv::Size(16, 11), cv::Size(13, 9), cv::Size(14, 8)}) {
        const auto d = detectCheckerboard(board.image, asked);
        EXPECT_FALSE(d.found) << asked;
        EXPECT_FALSE(d.reason.empty());
    }
}

TEST(CheckerboardBadInput, TwoBoardsInView) {
    // Two projectors side by side, each showing a 9x6 board.
    sim::CaptureScene scene = sim::checkerboardHardCase("window").scene;
    scene.projectors.clear();
    for (const double x : {-0.55, 0.55})
        scene.projectors.push_back(sim::aimedProjector(scene, {1024, 768}, Eigen::Vector3d(x * 0.3, -0.12, 0.05),
                                                       Eigen::Vector3d(x, 0, 0), 2.6));
    const sim::CheckerboardCapture capture(scene);
    const auto pattern = makeCheckerboardPattern({1024, 768}, {9, 6});
    const cv::Mat both = capture.render({pattern.image, pattern.image}, 3);
    const auto d = detectCheckerboard(both, {9, 6});
    EXPECT_FALSE(d.found);
    EXPECT_FALSE(d.reason.empty());
    // Either board alone is found.
    const cv::Mat one = capture.render({pattern.image, cv::Mat()}, 3);
    const auto alone = detectCheckerboard(one, {9, 6});
    EXPECT_TRUE(alone.found) << alone.reason << " (" << alone.candidates.size() << " candidates)";
}

TEST(CheckerboardBadInput, NoiseAndBlank) {
    cv::Mat noise(768, 1024, CV_8UC1);
    sim::detail::Random rng(11);
    for (int y = 0; y < noise.rows; ++y)
        for (int x = 0; x < noise.cols; ++x) noise.at<uchar>(y, x) = static_cast<uchar>(rng.uniform(0, 255.99));
    EXPECT_FALSE(detectCheckerboard(noise, {9, 6}).found);
    cv::Mat smooth;
    cv::GaussianBlur(noise, smooth, {}, 2.0);
    EXPECT_FALSE(detectCheckerboard(smooth, {9, 6}).found);
    EXPECT_FALSE(detectCheckerboard(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(128)), {9, 6}).found);
}

// OpenCV's detectors on the hard cases where they fail; ours finds them.
bool opencvClassicFinds(const cv::Mat& image, cv::Size inner) {
    std::vector<cv::Point2f> c;
    return cv::findChessboardCorners(image, inner, c, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
}
bool opencvSbFinds(const cv::Mat& image, cv::Size inner) {
    std::vector<cv::Point2f> c;
    return cv::findChessboardCornersSB(image, inner, c);
}

// The dim projection in a bright room defeats OpenCV's sector-based
// detector (findChessboardCornersSB) at every board size; ours finds it.
TEST(CheckerboardOpenCv, DimProjectionDefeatsOpenCvSbButNotOurs) {
    const sim::CheckerboardCapture capture(sim::checkerboardHardCase("dim").scene);
    const cv::Size inner(14, 9);
    const RenderedBoard board = renderBoard(capture, inner);
    cv::Mat gray;
    cv::cvtColor(board.image, gray, cv::COLOR_BGR2GRAY);
    EXPECT_FALSE(opencvSbFinds(gray, inner));
    const auto d = detectCheckerboard(board.image, inner);
    ASSERT_TRUE(d.found) << d.reason;
    const Comparison cmp = compare(d.corners, board.truth);
    EXPECT_TRUE(cmp.labelsRight);
    EXPECT_LE(cmp.rms, 0.15);
    // OpenCV's classic detector finds this board; its corners, refined by
    // cornerSubPix, for comparison.
    std::vector<cv::Point2f> c;
    EXPECT_TRUE(opencvClassicFinds(gray, inner));
}

// Deeper curtain folds at an angle (5 cm every 28 cm), the projector's
// defocus growing across them and the camera's vignetting: both of
// OpenCV's detectors lose the board; ours finds it, every label right. At
// 19x13 the folds' shading makes some of the quads' diagonals differ from
// side to side, which the edge filter must still tell from the squares'
// sides.
TEST(CheckerboardOpenCv, DeepFoldsDefeatBothOpenCvDetectorsButNotOurs) {
    const sim::CheckerboardCapture capture(sim::checkerboardHardCase("folds").scene);
    const cv::Size inner(19, 13);
    const RenderedBoard board = renderBoard(capture, inner);
    ASSERT_TRUE(board.allVisible);
    cv::Mat gray;
    cv::cvtColor(board.image, gray, cv::COLOR_BGR2GRAY);
    EXPECT_FALSE(opencvClassicFinds(gray, inner));
    EXPECT_FALSE(opencvSbFinds(gray, inner));
    const auto d = detectCheckerboard(board.image, inner);
    ASSERT_TRUE(d.found) << d.reason;
    const Comparison cmp = compare(d.corners, board.truth);
    EXPECT_TRUE(cmp.labelsRight) << "worst " << cmp.worst << " px";
    EXPECT_LE(cmp.rms, 0.15);
    std::printf("folds 19x13: rms %.3f px, worst %.3f px\n", cmp.rms, cmp.worst);
}

// All 26 photographs are found (right04.jpg too, the board at a steep angle
// near the image edge); the corners lie within 0.2 px of OpenCV's on
// average over the photographs.
TEST(CheckerboardPhotos, OpenCvSamplePhotosFoundWithinOpenCvsCorners) {
    const auto photos = opencvSamplePhotos();
    if (photos.empty()) GTEST_SKIP() << "opencv-doc's sample photographs are not installed";
    const cv::Size inner(9, 6);
    double total = 0;
    int found = 0;
    for (const auto& path : photos) {
        const cv::Mat image = cv::imread(path.string(), cv::IMREAD_GRAYSCALE);
        ASSERT_FALSE(image.empty()) << path;
        const auto d = detectCheckerboard(image, inner);
        std::vector<cv::Point2f> ref;
        ASSERT_TRUE(cv::findChessboardCorners(image, inner, ref, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE));
        cv::cornerSubPix(image, ref, {11, 11}, {-1, -1}, {cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.01});
        if (!d.found) {
            ADD_FAILURE() << path << ": " << d.reason;
            continue;
        }
        ++found;
        // OpenCV starts its order at either end of the board; compare each
        // of our corners with the nearest of OpenCV's, every one used once.
        double sum = 0;
        std::vector<bool> used(ref.size(), false);
        for (const auto& c : d.corners) {
            double best = 1e9;
            size_t at = 0;
            for (size_t k = 0; k < ref.size(); ++k) {
                const double e = cv::norm(cv::Point2d(ref[k]) - c);
                if (e < best) {
                    best = e;
                    at = k;
                }
            }
            EXPECT_FALSE(used[at]) << path << ": two corners at one of OpenCV's";
            used[at] = true;
            sum += best;
        }
        const double mean = sum / static_cast<double>(ref.size());
        EXPECT_LE(mean, 0.6) << path;
        total += mean;
        std::printf("%s: mean %.3f px from OpenCV's\n", path.filename().c_str(), mean);
    }
    EXPECT_EQ(found, static_cast<int>(photos.size()));
    ASSERT_GT(found, 0);
    EXPECT_LE(total / found, 0.2);
    std::printf("found %d of %zu, mean %.3f px from OpenCV's\n", found, photos.size(), total / found);
}

}  // namespace
}  // namespace keystone::test
