#include "vision/camera_calibration.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "vision/surface/checkerboard.hpp"

namespace keystone::vision {

namespace {

void checkBoard(cv::Size inner, double squareMetres) {
    if (inner.width < 2 || inner.height < 2)
        throw std::invalid_argument("the board needs at least 2x2 inner corners");
    if (!(squareMetres > 0) || !std::isfinite(squareMetres))
        throw std::invalid_argument("the square size must be a positive number of metres");
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

struct Solve {
    cv::Mat K, dist;
    double rms = 0;
    std::vector<double> perView;
};

Solve solve(const std::vector<const CalibrationView*>& views, cv::Size imageSize,
            const std::vector<cv::Point3f>& object, int flags) {
    std::vector<std::vector<cv::Point3f>> objectPoints(views.size(), object);
    std::vector<std::vector<cv::Point2f>> imagePoints;
    imagePoints.reserve(views.size());
    for (const auto* v : views) imagePoints.push_back(v->corners);
    Solve s;
    std::vector<cv::Mat> rvecs, tvecs;
    cv::Mat stdIntrinsics, stdExtrinsics, perView;
    s.rms = cv::calibrateCamera(objectPoints, imagePoints, imageSize, s.K, s.dist, rvecs, tvecs, stdIntrinsics,
                                stdExtrinsics, perView, flags);
    perView.reshape(1, 1).convertTo(perView, CV_64F);
    s.perView.assign(perView.begin<double>(), perView.end<double>());
    return s;
}

}  // namespace

std::optional<BoardCorners> findBoardCorners(const cv::Mat& image, cv::Size inner, CornerDetectors detectors) {
    if (detectors == CornerDetectors::ProjectThenOpenCV) {
        const auto d = surface::detectCheckerboard(image, inner);
        if (d.found) {
            BoardCorners b;
            b.source = CornerSource::Project;
            for (const auto& c : d.corners) b.corners.emplace_back(static_cast<float>(c.x), static_cast<float>(c.y));
            return b;
        }
    }
    cv::Mat gray;
    if (image.channels() == 1)
        gray = image;
    else
        cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    BoardCorners b;
    b.source = CornerSource::OpenCV;
    if (!cv::findChessboardCorners(gray, inner, b.corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
        return std::nullopt;
    // cornerSubPix's window (2 w + 1 px a side) must stay clear of the
    // neighbouring corners, or they pull the estimate: OpenCV's usual w = 11
    // moves corners of 25 px squares by up to 6 px. A quarter of the
    // smallest spacing between neighbours, capped at that usual 11.
    const auto corner = [&](int r, int c) { return b.corners[static_cast<size_t>(r * inner.width + c)]; };
    double spacing = 1e9;
    for (int r = 0; r < inner.height; ++r)
        for (int c = 0; c < inner.width; ++c) {
            if (c + 1 < inner.width) spacing = std::min(spacing, cv::norm(corner(r, c) - corner(r, c + 1)));
            if (r + 1 < inner.height) spacing = std::min(spacing, cv::norm(corner(r, c) - corner(r + 1, c)));
        }
    const int w = std::clamp(static_cast<int>(std::lround(spacing / 4)), 2, 11);
    cv::cornerSubPix(gray, b.corners, {w, w}, {-1, -1},
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 1e-4));
    return b;
}

std::vector<cv::Point3f> boardObjectPoints(cv::Size inner, double squareMetres) {
    checkBoard(inner, squareMetres);
    std::vector<cv::Point3f> out;
    out.reserve(static_cast<size_t>(inner.area()));
    for (int r = 0; r < inner.height; ++r)
        for (int c = 0; c < inner.width; ++c)
            out.emplace_back(static_cast<float>(c * squareMetres), static_cast<float>(r * squareMetres), 0.0f);
    return out;
}

CameraCalibrationResult calibrateCameraFromViews(const std::vector<CalibrationView>& views, cv::Size imageSize,
                                                 cv::Size inner, double squareMetres,
                                                 const CameraCalibrationOptions& options) {
    const auto object = boardObjectPoints(inner, squareMetres);
    if (imageSize.width <= 0 || imageSize.height <= 0) throw std::invalid_argument("the image size must be positive");
    const int minViews = std::max(3, options.minViews);
    for (const auto& v : views)
        if (v.corners.size() != object.size())
            throw std::invalid_argument("view '" + v.name + "' has " + std::to_string(v.corners.size()) +
                                        " corners, the board " + std::to_string(object.size()));
    if (static_cast<int>(views.size()) < minViews)
        throw std::runtime_error("the board was found in " + std::to_string(views.size()) + " image" +
                                 (views.size() == 1 ? "" : "s") + "; calibration needs at least " +
                                 std::to_string(minViews));

    CameraCalibrationResult result;
    result.views.resize(views.size());
    std::vector<size_t> used(views.size());
    for (size_t i = 0; i < views.size(); ++i) {
        used[i] = i;
        result.views[i].name = views[i].name;
    }

    // Drop one view at a time, the worst, and solve again: a single bad view
    // pulls the solution towards itself and inflates the others' errors, so
    // the next worst is judged only once it is gone.
    Solve s;
    for (;;) {
        std::vector<const CalibrationView*> subset;
        for (const size_t i : used) subset.push_back(&views[i]);
        s = solve(subset, imageSize, object, options.flags);
        for (size_t k = 0; k < used.size(); ++k) result.views[used[k]].rmsPx = s.perView[k];
        if (static_cast<int>(used.size()) <= minViews) break;
        const double med = median(s.perView);
        const size_t worst =
            static_cast<size_t>(std::max_element(s.perView.begin(), s.perView.end()) - s.perView.begin());
        const double limit = std::max(options.rejectFactor * med, options.rejectMinPx);
        if (!(s.perView[worst] > limit)) break;
        const auto& name = views[used[worst]].name;
        char line[256];
        std::snprintf(line, sizeof line, "reprojection RMS %.3f px, above %.3f px (%.1fx the median %.3f px)",
                      s.perView[worst], limit, options.rejectFactor, med);
        result.rejected.push_back(name);
        result.messages.push_back(name + ": dropped, " + line);
        used.erase(used.begin() + static_cast<std::ptrdiff_t>(worst));
    }
    for (const size_t i : used) result.views[i].used = true;

    result.rmsPx = s.rms;
    result.camera.width = imageSize.width;
    result.camera.height = imageSize.height;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) result.camera.K(r, c) = s.K.at<double>(r, c);
    cv::Mat d;
    s.dist.reshape(1, 1).convertTo(d, CV_64F);
    const auto at = [&](int k) { return k < d.cols ? d.at<double>(0, k) : 0.0; };
    result.camera.distortion = {at(0), at(1), at(2), at(3), at(4)};
    return result;
}

}  // namespace keystone::vision
