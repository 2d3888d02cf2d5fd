// Camera intrinsics from checkerboard views: against OpenCV's own
// calibration on its sample photographs, against the truth on simulated
// boards, and the rejection of a view that does not fit.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "vision/camera.hpp"
#include "vision/camera_calibration.hpp"

namespace keystone::vision {
namespace {

const cv::Size kInner(9, 6);

// OpenCV's sample photographs of a 9x6 board (left01.jpg ... left14.jpg,
// left10 is not among them), where Debian's opencv-doc package puts them.
std::vector<std::filesystem::path> samplePhotos() {
    const std::filesystem::path dir = "/usr/share/doc/opencv-doc/examples/data";
    std::vector<std::filesystem::path> out;
    for (int i = 1; i <= 14; ++i) {
        char name[32];
        std::snprintf(name, sizeof name, "left%02d.jpg", i);
        if (std::filesystem::exists(dir / name)) out.push_back(dir / name);
    }
    return out;
}

struct Reference {
    double fx = 0, fy = 0, rms = 0;
};

Reference openCVCalibration(const std::vector<std::vector<cv::Point2f>>& corners, cv::Size size, double square) {
    cv::Mat K, d;
    std::vector<cv::Mat> rvecs, tvecs;
    const std::vector<std::vector<cv::Point3f>> object(corners.size(), boardObjectPoints(kInner, square));
    Reference r;
    r.rms = cv::calibrateCamera(object, corners, size, K, d, rvecs, tvecs);
    r.fx = K.at<double>(0, 0);
    r.fy = K.at<double>(1, 1);
    return r;
}

// OpenCV's own procedure as its calibration sample runs it
// (findChessboardCorners, cornerSubPix with an 11x11 half-window,
// calibrateCamera) is the reference. On these 640x480 photographs, whose
// squares are some 25 px, the 11 px half-window reaches the neighbouring
// corners and moves left02.jpg's by up to 6 px: OpenCV's own result file
// (left_intrinsics.yml in opencv-doc) lists that view at 1.18 px against
// 0.16-0.38 px for the others, and it pulls the focal length 0.6% away from
// every calibration without it. The focal lengths are therefore compared
// with the reference over the views that fit it (left02 dropped by the same
// rule as ours) and with OpenCV's procedure at a 5x5 half-window, which fits
// the squares; the RMS with the reference over all views.
TEST(CameraCalibration, MatchesOpenCVOnItsSamplePhotographs) {
    const auto photos = samplePhotos();
    if (photos.size() < 10) GTEST_SKIP() << "opencv-doc's sample photographs are not installed";
    const double square = 0.025;

    std::vector<std::vector<cv::Point2f>> ref11, ref5;
    std::vector<CalibrationView> views, ref11Views;
    cv::Size size;
    for (const auto& p : photos) {
        const cv::Mat image = cv::imread(p.string(), cv::IMREAD_COLOR);
        ASSERT_FALSE(image.empty()) << p;
        size = image.size();
        cv::Mat gray;
        cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
        std::vector<cv::Point2f> c;
        if (cv::findChessboardCorners(gray, kInner, c, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
            const cv::TermCriteria criteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 1e-4);
            auto c5 = c;
            cv::cornerSubPix(gray, c, {11, 11}, {-1, -1}, criteria);
            cv::cornerSubPix(gray, c5, {5, 5}, {-1, -1}, criteria);
            ref11.push_back(c);
            ref5.push_back(c5);
            ref11Views.push_back({p.filename().string(), c});
        }
        const auto found = findBoardCorners(image, kInner);
        if (found) views.push_back({p.filename().string(), found->corners});
    }
    ASSERT_GE(ref11.size(), 10u);
    ASSERT_GE(views.size(), ref11.size());
    const Reference all11 = openCVCalibration(ref11, size, square);
    const Reference fit5 = openCVCalibration(ref5, size, square);
    const auto fit11 = calibrateCameraFromViews(ref11Views, size, kInner, square);

    const auto result = calibrateCameraFromViews(views, size, kInner, square);
    const double fx = result.camera.K(0, 0), fy = result.camera.K(1, 1);
    std::printf("ours: fx %.3f fy %.3f rms %.4f px over %zu views (%zu dropped)\n", fx, fy, result.rmsPx,
                views.size() - result.rejected.size(), result.rejected.size());
    std::printf("OpenCV 11x11, all views: fx %.3f fy %.3f rms %.4f px\n", all11.fx, all11.fy, all11.rms);
    std::printf("OpenCV 11x11, %zu dropped: fx %.3f fy %.3f rms %.4f px\n", fit11.rejected.size(), fit11.camera.K(0, 0),
                fit11.camera.K(1, 1), fit11.rmsPx);
    std::printf("OpenCV 5x5, all views: fx %.3f fy %.3f rms %.4f px\n", fit5.fx, fit5.fy, fit5.rms);
    EXPECT_EQ(fit11.rejected, std::vector<std::string>{"left02.jpg"});
    EXPECT_LT(std::abs(fx / fit11.camera.K(0, 0) - 1), 0.005);
    EXPECT_LT(std::abs(fy / fit11.camera.K(1, 1) - 1), 0.005);
    EXPECT_LT(std::abs(fx / fit5.fx - 1), 0.005);
    EXPECT_LT(std::abs(fy / fit5.fy - 1), 0.005);
    EXPECT_LE(result.rmsPx, all11.rms + 0.02);
    EXPECT_LE(result.rmsPx, fit5.rms + 0.02);
    EXPECT_LE(result.rmsPx, fit11.rmsPx + 0.02);
    EXPECT_TRUE(result.rejected.empty());
    EXPECT_EQ(result.camera.width, size.width);
    EXPECT_EQ(result.camera.height, size.height);
}

// OpenCV's path, taken where the project's detector does not find the
// board: its cornerSubPix window fitted to the squares keeps left02.jpg's
// corners where the project's detector puts them, where the usual 11 px
// half-window moves them by pixels.
TEST(CameraCalibration, OpenCVFallbackFitsItsWindowToTheSquares) {
    const std::filesystem::path photo = "/usr/share/doc/opencv-doc/examples/data/left02.jpg";
    if (!std::filesystem::exists(photo)) GTEST_SKIP() << "opencv-doc's sample photographs are not installed";
    const cv::Mat image = cv::imread(photo.string(), cv::IMREAD_COLOR);
    ASSERT_FALSE(image.empty());
    const auto project = findBoardCorners(image, kInner);
    const auto opencv = findBoardCorners(image, kInner, CornerDetectors::OpenCVOnly);
    ASSERT_TRUE(project && opencv);
    EXPECT_EQ(project->source, CornerSource::Project);
    EXPECT_EQ(opencv->source, CornerSource::OpenCV);
    cv::Mat gray;
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    std::vector<cv::Point2f> usual;
    ASSERT_TRUE(
        cv::findChessboardCorners(gray, kInner, usual, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE));
    cv::cornerSubPix(gray, usual, {11, 11}, {-1, -1},
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 1e-4));
    // Nearest project corner to each (the two may label from opposite ends).
    const auto worstDistance = [&](const std::vector<cv::Point2f>& corners) {
        double worst = 0;
        for (const auto& c : corners) {
            double best = 1e9;
            for (const auto& p : project->corners) best = std::min(best, cv::norm(c - p));
            worst = std::max(worst, best);
        }
        return worst;
    };
    EXPECT_LT(worstDistance(opencv->corners), 0.5);
    EXPECT_GT(worstDistance(usual), 2.0);  // what the fitted window avoids
}

// A camera with a strong lens, and a printed 9x6 board of 30 mm squares.
CameraModel simulatedCamera() {
    CameraModel cam;
    cam.width = 1024;
    cam.height = 768;
    cam.K << 880.0, 0, 515.3, 0, 884.0, 380.7, 0, 0, 1;
    cam.distortion = {-0.18, 0.06, 8e-4, -5e-4, 0};
    return cam;
}

struct BoardPose {
    double rx, ry, rz;  // degrees, about the camera's x, y, z
    double x, y, z;     // board centre in the camera frame, metres
};

const BoardPose kPoses[] = {
    {0, 0, 0, 0, 0, 0.55},           {28, 0, 5, 0.02, -0.01, 0.62},  {-28, 0, -4, -0.02, 0.01, 0.6},
    {0, 32, 8, 0.01, 0.02, 0.62},    {0, -32, -6, 0, -0.02, 0.6},    {18, 22, 12, -0.13, -0.09, 0.7},
    {-20, -22, -10, 0.13, 0.09, 0.7}, {15, -24, 20, 0.14, -0.09, 0.72}, {-16, 20, -15, -0.14, 0.1, 0.72},
    {8, 12, 90, 0, 0, 0.6},
};

constexpr double kSquare = 0.03;

Eigen::Matrix3d rotation(const BoardPose& p) {
    const double d = M_PI / 180;
    const Eigen::AngleAxisd z(p.rz * d, Eigen::Vector3d::UnitZ()), y(p.ry * d, Eigen::Vector3d::UnitY()),
        x(p.rx * d, Eigen::Vector3d::UnitX());
    return (z * y * x).toRotationMatrix();
}

// Board point (metres, origin at the top-left inner corner) -> camera frame.
Eigen::Vector3d boardToCamera(const BoardPose& p, const Eigen::Vector2d& b) {
    const Eigen::Vector3d centre((kInner.width - 1) * kSquare / 2, (kInner.height - 1) * kSquare / 2, 0);
    return rotation(p) * (Eigen::Vector3d(b.x(), b.y(), 0) - centre) + Eigen::Vector3d(p.x, p.y, p.z);
}

// The printed board as seen by the camera: the print (2 px per mm, a white
// margin of one square) mapped through the pose's homography onto the
// undistorted image, the lens distortion applied by sampling at each sensor
// pixel's undistorted position, then the optics' blur and sensor noise.
class BoardRenderer {
public:
    explicit BoardRenderer(const CameraModel& cam) : cam_(cam) {
        const int sq = static_cast<int>(kSquare * kPrintPxPerM);
        const cv::Size squares(kInner.width + 1, kInner.height + 1);
        print_ = cv::Mat(sq * (squares.height + 2), sq * (squares.width + 2), CV_32F, cv::Scalar(215));
        for (int r = 0; r < squares.height; ++r)
            for (int c = 0; c < squares.width; ++c)
                if ((r + c) % 2 == 0) print_(cv::Rect((c + 1) * sq, (r + 1) * sq, sq, sq)).setTo(35);
        // Pre-filtered against aliasing where the print is shrunk.
        cv::GaussianBlur(print_, print_, {0, 0}, 1.0);
        origin_ = 2.0 * sq - 0.5;  // print px of the first inner corner (pixel centres at integers)
        undistorted_ = cv::Mat(cam.height, cam.width, CV_32FC2);
        for (int y = 0; y < cam.height; ++y)
            for (int x = 0; x < cam.width; ++x) {
                const Eigen::Vector2d u = cam.undistort({x, y});
                undistorted_.at<cv::Vec2f>(y, x) = {static_cast<float>(u.x()), static_cast<float>(u.y())};
            }
    }

    cv::Mat render(const BoardPose& pose, uint64_t seed) const {
        // Undistorted camera px <- print px: K [r1 r2 t'] A.
        const Eigen::Vector3d o = boardToCamera(pose, {0, 0});
        const Eigen::Matrix3d R = rotation(pose);
        Eigen::Matrix3d M;
        M << R.col(0), R.col(1), o;
        Eigen::Matrix3d A;
        A << 1 / kPrintPxPerM, 0, -origin_ / kPrintPxPerM, 0, 1 / kPrintPxPerM, -origin_ / kPrintPxPerM, 0, 0, 1;
        const Eigen::Matrix3d Hinv = (cam_.K * M * A).inverse();
        cv::Mat H(3, 3, CV_64F);
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) H.at<double>(r, c) = Hinv(r, c);
        cv::Mat map, out;
        cv::perspectiveTransform(undistorted_, map, H);
        cv::remap(print_, out, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(90));
        cv::GaussianBlur(out, out, {0, 0}, 0.8);
        cv::Mat noise(out.size(), CV_32F);
        cv::RNG rng(seed);
        rng.fill(noise, cv::RNG::NORMAL, 0, 2.0);
        out += noise;
        cv::Mat image;
        out.convertTo(image, CV_8U);
        return image;
    }

    // Where the pose's inner corners fall in the camera image.
    std::vector<cv::Point2f> corners(const BoardPose& pose) const {
        std::vector<cv::Point2f> out;
        for (const auto& p : boardObjectPoints(kInner, kSquare)) {
            const Eigen::Vector2d px = cam_.project(boardToCamera(pose, {p.x, p.y}));
            out.emplace_back(static_cast<float>(px.x()), static_cast<float>(px.y()));
        }
        return out;
    }

private:
    static constexpr double kPrintPxPerM = 2000;
    CameraModel cam_;
    cv::Mat print_;
    double origin_ = 0;
    cv::Mat undistorted_;
};

TEST(CameraCalibration, FocalLengthWithinAThirdOfAPercentOnSimulatedBoards) {
    const CameraModel truth = simulatedCamera();
    const BoardRenderer renderer(truth);
    std::vector<CalibrationView> views, fallbackViews;
    uint64_t seed = 1;
    for (const auto& pose : kPoses) {
        const auto expected = renderer.corners(pose);
        for (const auto& c : expected) {
            ASSERT_GT(std::min(c.x, c.y), 15.0f) << "pose " << seed << " leaves the image";
            ASSERT_LT(c.x, truth.width - 15.0f) << "pose " << seed << " leaves the image";
            ASSERT_LT(c.y, truth.height - 15.0f) << "pose " << seed << " leaves the image";
        }
        const cv::Mat image = renderer.render(pose, seed);
        const auto found = findBoardCorners(image, kInner);
        ASSERT_TRUE(found) << "pose " << seed;
        // The detector's labelling may start at any corner the camera sees
        // as the top-left; the calibration does not mind, but the check
        // against the truth here does, so it is made order-free.
        double worst = 0;
        for (const auto& c : found->corners) {
            double best = 1e9;
            for (const auto& e : expected) best = std::min(best, cv::norm(c - e));
            worst = std::max(worst, best);
        }
        EXPECT_LT(worst, 0.5) << "pose " << seed;
        views.push_back({"pose" + std::to_string(seed), found->corners});
        const auto fallback = findBoardCorners(image, kInner, CornerDetectors::OpenCVOnly);
        ASSERT_TRUE(fallback) << "pose " << seed;
        fallbackViews.push_back({"pose" + std::to_string(seed), fallback->corners});
        ++seed;
    }
    const auto result = calibrateCameraFromViews(views, {truth.width, truth.height}, kInner, kSquare);
    std::printf("fx %.3f (truth %.3f) fy %.3f (truth %.3f) cx %.2f cy %.2f k1 %.4f rms %.4f px, %zu dropped\n",
                result.camera.K(0, 0), truth.K(0, 0), result.camera.K(1, 1), truth.K(1, 1), result.camera.K(0, 2),
                result.camera.K(1, 2), result.camera.distortion.k1, result.rmsPx, result.rejected.size());
    EXPECT_LT(std::abs(result.camera.K(0, 0) / truth.K(0, 0) - 1), 0.003);
    EXPECT_LT(std::abs(result.camera.K(1, 1) / truth.K(1, 1) - 1), 0.003);
    EXPECT_NEAR(result.camera.K(0, 2), truth.K(0, 2), 3.0);
    EXPECT_NEAR(result.camera.K(1, 2), truth.K(1, 2), 3.0);
    EXPECT_LT(result.rmsPx, 0.3);
    EXPECT_TRUE(result.rejected.empty());

    // OpenCV's corners, as taken where the project's detector fails.
    const auto viaOpenCV = calibrateCameraFromViews(fallbackViews, {truth.width, truth.height}, kInner, kSquare);
    std::printf("OpenCV's corners: fx %.3f fy %.3f rms %.4f px\n", viaOpenCV.camera.K(0, 0), viaOpenCV.camera.K(1, 1),
                viaOpenCV.rmsPx);
    EXPECT_LT(std::abs(viaOpenCV.camera.K(0, 0) / truth.K(0, 0) - 1), 0.003);
    EXPECT_LT(std::abs(viaOpenCV.camera.K(1, 1) / truth.K(1, 1) - 1), 0.003);
}

// Corners projected exactly, with a little noise: the fast path to the
// rejection logic.
std::vector<CalibrationView> projectedViews(const CameraModel& cam, uint64_t seed) {
    std::vector<CalibrationView> views;
    cv::RNG rng(seed);
    int i = 0;
    for (const auto& pose : kPoses) {
        CalibrationView v;
        v.name = "view" + std::to_string(i++);
        for (const auto& p : boardObjectPoints(kInner, kSquare)) {
            const Eigen::Vector2d px = cam.project(boardToCamera(pose, {p.x, p.y}));
            v.corners.emplace_back(static_cast<float>(px.x() + rng.gaussian(0.1)),
                                   static_cast<float>(px.y() + rng.gaussian(0.1)));
        }
        views.push_back(v);
    }
    return views;
}

TEST(CameraCalibration, DropsAViewThatDoesNotFitAndCalibratesAgain) {
    const CameraModel truth = simulatedCamera();
    auto views = projectedViews(truth, 3);
    // view4's corners are 1.5 px off, alternately left and right, as a
    // detector that latched onto the wrong edges would leave them: no pose
    // or lens absorbs that.
    for (size_t i = 0; i < views[4].corners.size(); ++i) views[4].corners[i].x += i % 2 ? 1.5f : -1.5f;
    const auto result = calibrateCameraFromViews(views, {truth.width, truth.height}, kInner, kSquare);
    ASSERT_EQ(result.rejected, std::vector<std::string>{"view4"});
    ASSERT_EQ(result.messages.size(), 1u);
    EXPECT_NE(result.messages[0].find("view4: dropped"), std::string::npos) << result.messages[0];
    EXPECT_FALSE(result.views[4].used);
    EXPECT_GT(result.views[4].rmsPx, 1.0);
    for (size_t i = 0; i < views.size(); ++i)
        if (i != 4) {
            EXPECT_TRUE(result.views[i].used) << i;
        }
    EXPECT_LT(result.rmsPx, 0.2);
    EXPECT_LT(std::abs(result.camera.K(0, 0) / truth.K(0, 0) - 1), 0.003);

    // The same views, all good: none dropped.
    const auto clean = calibrateCameraFromViews(projectedViews(truth, 3), {truth.width, truth.height}, kInner, kSquare);
    EXPECT_TRUE(clean.rejected.empty());
    EXPECT_LT(std::abs(clean.camera.K(0, 0) / truth.K(0, 0) - 1), 0.001);
}

TEST(CameraCalibration, RefusesTooFewViewsAndBadBoards) {
    const CameraModel truth = simulatedCamera();
    auto views = projectedViews(truth, 5);
    views.resize(2);
    try {
        calibrateCameraFromViews(views, {truth.width, truth.height}, kInner, kSquare);
        FAIL() << "two views accepted";
    } catch (const std::runtime_error& e) {
        EXPECT_NE(std::string(e.what()).find("at least 3"), std::string::npos) << e.what();
    }
    views = projectedViews(truth, 5);
    EXPECT_THROW(calibrateCameraFromViews(views, {truth.width, truth.height}, kInner, 0.0), std::invalid_argument);
    EXPECT_THROW(calibrateCameraFromViews(views, {truth.width, truth.height}, kInner, NAN), std::invalid_argument);
    EXPECT_THROW(calibrateCameraFromViews(views, {truth.width, truth.height}, {8, 6}, kSquare), std::invalid_argument);
    EXPECT_THROW(calibrateCameraFromViews(views, {0, 0}, kInner, kSquare), std::invalid_argument);
}

}  // namespace
}  // namespace keystone::vision
