#include "vision/camera_session.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace keystone::vision {

namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
const char* const kCellNames[9] = {"top left", "top",    "top right",   "left",        "middle",
                                   "right",    "bottom left", "bottom", "bottom right"};

double cornerMotion(const std::vector<cv::Point2f>& a, const std::vector<cv::Point2f>& b) {
    double m = 0;
    for (size_t i = 0; i < a.size() && i < b.size(); ++i) m = std::max(m, static_cast<double>(cv::norm(a[i] - b[i])));
    return m;
}

}  // namespace

CameraSession::CameraSession(CameraModel guess, cv::Size inner, double squareMetres, CameraSessionOptions options)
    : guess_(std::move(guess)), inner_(inner), square_(squareMetres), options_(options),
      object_(boardObjectPoints(inner, squareMetres)) {
    options_.stillFrames = std::max(2, options_.stillFrames);
    options_.maxViews = std::max(3, options_.maxViews);
    options_.minViews = std::clamp(options_.minViews, 3, options_.maxViews);
    guidance_ = "show the printed board to the camera, all of it, and hold it still";
}

CameraSessionStep CameraSession::advise(const std::string& message) {
    if (message == guidance_) return {};
    guidance_ = message;
    return {CameraSessionEvent::Guidance, message};
}

bool CameraSession::shapeOf(const std::vector<cv::Point2f>& corners, Shape* out) const {
    // The board's turn from its pose under the guessed camera: the normal
    // n = R e_z of the board's plane, flipped to point away from the camera
    // (a detector may number the corners mirrored).
    cv::Mat K(3, 3, CV_64F), dist = (cv::Mat_<double>(1, 5) << guess_.distortion.k1, guess_.distortion.k2,
                                     guess_.distortion.p1, guess_.distortion.p2, guess_.distortion.k3);
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) K.at<double>(r, c) = guess_.K(r, c);
    cv::Mat rvec, tvec;
    if (!cv::solvePnP(object_, corners, K, dist, rvec, tvec, false, cv::SOLVEPNP_IPPE)) return false;
    cv::Mat R;
    cv::Rodrigues(rvec, R);
    double n[3] = {R.at<double>(0, 2), R.at<double>(1, 2), R.at<double>(2, 2)};
    if (n[2] < 0)
        for (double& v : n) v = -v;
    out->yawDeg = std::atan2(n[0], n[2]) * kRadToDeg;
    out->pitchDeg = std::atan2(n[1], n[2]) * kRadToDeg;
    const int cols = inner_.width, last = static_cast<int>(corners.size()) - 1;
    const std::vector<cv::Point2f> outline = {corners[0], corners[static_cast<size_t>(cols - 1)],
                                              corners[static_cast<size_t>(last)],
                                              corners[static_cast<size_t>(last - cols + 1)]};
    const double imageArea = static_cast<double>(guess_.width) * guess_.height;
    out->area = std::abs(cv::contourArea(outline)) / imageArea;
    cv::Point2d sum(0, 0);
    std::fill(std::begin(out->cells), std::end(out->cells), 0);
    for (const auto& c : corners) {
        sum += cv::Point2d(c.x, c.y);
        const int cx = std::clamp(static_cast<int>(3 * (c.x + 0.5) / guess_.width), 0, 2);
        const int cy = std::clamp(static_cast<int>(3 * (c.y + 0.5) / guess_.height), 0, 2);
        ++out->cells[3 * cy + cx];
    }
    out->centre = sum / static_cast<double>(corners.size());
    return std::isfinite(out->yawDeg) && std::isfinite(out->pitchDeg);
}

bool CameraSession::novel(const Shape& s) const {
    for (const auto& t : shapes_) {
        const bool turned = std::abs(s.yawDeg - t.yawDeg) > 8 || std::abs(s.pitchDeg - t.pitchDeg) > 8;
        const bool scaled = std::abs(s.area / t.area - 1) > 0.3;
        const bool moved = cv::norm(s.centre - t.centre) > 0.15 * guess_.width;
        if (!turned && !scaled && !moved) return false;
    }
    return true;
}

std::vector<std::string> CameraSession::missing() const {
    std::vector<std::string> out;
    bool left = false, right = false, top = false, bottom = false, nearView = false, farView = false;
    int cells[9] = {};
    for (const auto& s : shapes_) {
        left |= s.yawDeg < -options_.tiltDeg;
        right |= s.yawDeg > options_.tiltDeg;
        top |= s.pitchDeg < -options_.tiltDeg;
        bottom |= s.pitchDeg > options_.tiltDeg;
        nearView |= s.area >= options_.nearArea;
        farView |= s.area <= options_.farArea;
        for (int i = 0; i < 9; ++i) cells[i] += s.cells[i];
    }
    if (!left) out.emplace_back("tilt left: the board's left edge nearer");
    if (!right) out.emplace_back("tilt right: the board's right edge nearer");
    if (!top) out.emplace_back("tilt back: the board's top edge nearer");
    if (!bottom) out.emplace_back("tilt forward: the board's bottom edge nearer");
    if (!nearView) out.emplace_back("closer: the board over a fifth of the view");
    if (!farView) out.emplace_back("farther: the board smaller in the view");
    std::string corners, parts;
    for (int i = 0; i < 9; ++i) {
        if (cells[i] >= options_.cellCorners) continue;
        std::string& list = (i == 0 || i == 2 || i == 6 || i == 8) ? corners : parts;
        list += (list.empty() ? "" : ", ") + std::string(kCellNames[i]);
    }
    if (!corners.empty()) out.push_back("corners of the view not covered: " + corners);
    if (!parts.empty()) out.push_back("parts of the view not covered: " + parts);
    return out;
}

CameraSessionStep CameraSession::onFrame(const cv::Mat& frame) {
    if (complete_) return {};
    if (frame.cols != guess_.width || frame.rows != guess_.height) return {};
    const auto found = findBoardCorners(frame, inner_);
    if (!found) {
        still_.clear();
        char line[128];
        std::snprintf(line, sizeof line, "no %dx%d board seen: show all of it to the camera, in good light",
                      inner_.width, inner_.height);
        return advise(line);
    }
    still_.push_back(found->corners);
    if (still_.size() > static_cast<size_t>(options_.stillFrames)) still_.erase(still_.begin());
    if (still_.size() < static_cast<size_t>(options_.stillFrames)) return {};
    for (const auto& c : still_)
        if (cornerMotion(c, still_.back()) > options_.stillPx) return advise("board seen: hold it still");
    Shape shape;
    if (!shapeOf(found->corners, &shape)) return advise("board seen but its pose is unclear: hold it flatter");
    if (!novel(shape)) {
        const auto want = missing();
        return advise("view taken: move the board to a new pose" +
                      (want.empty() ? std::string() : " (" + want.front() + ")"));
    }
    char name[32];
    std::snprintf(name, sizeof name, "view %02d", viewCount() + 1);
    views_.push_back({name, found->corners});
    shapes_.push_back(shape);
    if (options_.keepFrames) frames_.push_back(frame.clone());
    still_.clear();
    const auto want = missing();
    complete_ = viewCount() >= options_.maxViews || (viewCount() >= options_.minViews && want.empty());
    char line[160];
    std::snprintf(line, sizeof line, "view %d taken (turned %.0f deg left-right, %.0f up-down, %.0f%% of the view)",
                  viewCount(), shape.yawDeg, shape.pitchDeg, 100 * shape.area);
    std::string message = line;
    if (complete_) {
        message += "; enough views, solving";
    } else {
        message += "; next: move the board to a new pose";
        if (!want.empty()) message += " (" + want.front() + ")";
        else message += " (" + std::to_string(options_.minViews - viewCount()) + " more)";
    }
    guidance_ = message;
    return {complete_ ? CameraSessionEvent::Complete : CameraSessionEvent::ViewTaken, message};
}

}  // namespace keystone::vision
