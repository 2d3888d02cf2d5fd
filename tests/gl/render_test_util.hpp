// Shared helpers of the renderer tests.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdlib>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <vector>

#include "gl/test_pattern.hpp"

namespace keystone::gl::testing {

// Colour bars with a diagonal sinusoid over them, lightly blurred: flat
// areas, hard-ish edges and fine detail in one image.
inline cv::Mat makeTestContent(cv::Size size) {
    cv::Mat img = makeTestPattern(TestPattern::ColourBars, size);
    for (int y = 0; y < img.rows; ++y) {
        auto* row = img.ptr<cv::Vec3b>(y);
        for (int x = 0; x < img.cols; ++x) {
            const double s = 40.0 * std::sin(0.45 * x + 0.3 * y);
            for (int c = 0; c < 3; ++c) row[x][c] = cv::saturate_cast<uchar>(row[x][c] * 0.8 + 25 + s);
        }
    }
    cv::GaussianBlur(img, img, cv::Size(0, 0), 0.8);
    return img;
}

// PSNR (dB) of two BGR8 images over the pixels where `mask` is non-zero;
// +inf when they agree exactly there.
inline double psnr(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
    double sum = 0;
    long n = 0;
    for (int y = 0; y < a.rows; ++y)
        for (int x = 0; x < a.cols; ++x) {
            if (!mask.at<uchar>(y, x)) continue;
            const auto& pa = a.at<cv::Vec3b>(y, x);
            const auto& pb = b.at<cv::Vec3b>(y, x);
            for (int c = 0; c < 3; ++c) {
                const double d = double(pa[c]) - double(pb[c]);
                sum += d * d;
            }
            ++n;
        }
    if (n == 0) return 0;  // nothing compared is a failure, not a pass
    const double mse = sum / (3.0 * n);
    return mse == 0 ? INFINITY : 10.0 * std::log10(255.0 * 255.0 / mse);
}

// Output pixels at least `margin` px inside the content: warps an all-white
// image and erodes the fully-white part.
inline cv::Mat interiorOfHomography(const Eigen::Matrix3d& H_out_in, cv::Size in, cv::Size out, int margin) {
    cv::Matx33d H;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) H(r, c) = H_out_in(r, c);
    cv::Mat white(in, CV_8UC1, cv::Scalar(255)), warped;
    cv::warpPerspective(white, warped, cv::Mat(H), out, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
    cv::erode(warped, warped, cv::getStructuringElement(cv::MORPH_RECT, {2 * margin + 1, 2 * margin + 1}));
    return warped;
}

inline cv::Mat interiorOfMap(const cv::Mat& mapX, const cv::Mat& mapY, cv::Size in, int margin) {
    cv::Mat inside = (mapX >= margin) & (mapY >= margin) & (mapX <= in.width - 1 - margin) &
                     (mapY <= in.height - 1 - margin);
    return inside;
}

inline int countNonZero(const cv::Mat& m) { return cv::countNonZero(m); }

// Set KEYSTONE_REQUIRE_EGL=1 where EGL must work (CI with Mesa): a missing
// EGL then fails instead of skipping.
inline bool eglRequired() {
    const char* v = std::getenv("KEYSTONE_REQUIRE_EGL");
    return v && std::string(v) == "1";
}

// A homography from four point pairs (content corners -> output points).
inline Eigen::Matrix3d homographyFromCorners(cv::Size in, const cv::Point2f (&dst)[4]) {
    const cv::Point2f src[4] = {{0, 0}, {float(in.width - 1), 0}, {float(in.width - 1), float(in.height - 1)},
                                {0, float(in.height - 1)}};
    const cv::Mat H = cv::getPerspectiveTransform(src, dst);
    Eigen::Matrix3d E;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) E(r, c) = H.at<double>(r, c);
    return E;
}

struct HomographyCase {
    const char* name;
    Eigen::Matrix3d H_out_in;
};

// The homographies of the GL-against-OpenCV comparisons (content 640x360
// into 854x480 in the renderer tests).
inline std::vector<HomographyCase> homographyCases(cv::Size in, cv::Size out) {
    std::vector<HomographyCase> cases;
    const double cx = (out.width - 1) / 2.0, cy = (out.height - 1) / 2.0;
    const double ix = (in.width - 1) / 2.0, iy = (in.height - 1) / 2.0;
    Eigen::Matrix3d toOrigin = Eigen::Matrix3d::Identity(), fromOrigin = Eigen::Matrix3d::Identity();
    toOrigin(0, 2) = -ix;
    toOrigin(1, 2) = -iy;
    fromOrigin(0, 2) = cx;
    fromOrigin(1, 2) = cy;

    Eigen::Matrix3d sub = Eigen::Matrix3d::Identity();
    sub(0, 2) = 100.37;
    sub(1, 2) = 60.71;
    cases.push_back({"subpixel translation", sub});

    const double a = 17.0 * M_PI / 180.0, s = 1.1;
    Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
    rot.topLeftCorner<2, 2>() << s * std::cos(a), -s * std::sin(a), s * std::sin(a), s * std::cos(a);
    cases.push_back({"rotation 17 deg, scale 1.1", fromOrigin * rot * toOrigin});

    Eigen::Matrix3d mag = Eigen::Matrix3d::Identity();
    mag(0, 0) = mag(1, 1) = 2.3;
    cases.push_back({"magnification 2.3", fromOrigin * mag * toOrigin});

    Eigen::Matrix3d mini = Eigen::Matrix3d::Identity();
    mini(0, 0) = mini(1, 1) = 0.55;
    cases.push_back({"minification 0.55", fromOrigin * mini * toOrigin});

    // Keystone: a trapezoid whose top edge is half as long as the bottom.
    const cv::Point2f trap[4] = {{300, 40}, {560, 50}, {820, 450}, {30, 430}};
    cases.push_back({"strong perspective (keystone trapezoid)", homographyFromCorners(in, trap)});

    // Perspective in both axes with a rotation.
    const cv::Point2f twist[4] = {{120, 10}, {780, 110}, {640, 470}, {60, 300}};
    cases.push_back({"perspective + rotation", homographyFromCorners(in, twist)});
    return cases;
}

}  // namespace keystone::gl::testing
