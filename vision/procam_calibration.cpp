#include "vision/procam_calibration.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include "vision/projection_matrix.hpp"

namespace keystone::vision {

Eigen::Vector2d CrossGrid::centre(int i) const {
    const int c = i % cols, r = i / cols;
    const double x0 = marginPx, x1 = width - 1 - marginPx, y0 = marginPx, y1 = height - 1 - marginPx;
    const double x = cols > 1 ? x0 + (x1 - x0) * c / (cols - 1) : (width - 1) / 2.0;
    const double y = rows > 1 ? y0 + (y1 - y0) * r / (rows - 1) : (height - 1) / 2.0;
    return {std::round(x), std::round(y)};
}

int CrossGrid::bits() const {
    int b = 0;
    while ((1 << b) < count()) ++b;
    return b;
}

namespace {

// Cameras encode light with a transfer curve (gamma about 2.2). An edge blurred
// in linear light crosses half-way between its two sides in linear values,
// not in encoded ones: the card's edges are located after linearising.
constexpr double kCameraGamma = 2.2;

// A cross centred on pixel centre c: strokes of 2 * (thickness / 2) + 1
// pixels, an odd count so the cross is symmetric about c and its centroid
// (what the detection measures) is c itself.
void drawCross(cv::Mat& img, const Eigen::Vector2d& c, int arm, int thickness) {
    const int cx = static_cast<int>(c.x()), cy = static_cast<int>(c.y());
    const int h = thickness / 2;  // stroke pixels cx - h .. cx + h
    cv::rectangle(img, cv::Point(cx - arm, cy - h), cv::Point(cx + arm, cy + h), cv::Scalar::all(255), cv::FILLED);
    cv::rectangle(img, cv::Point(cx - h, cy - arm), cv::Point(cx + h, cy + arm), cv::Scalar::all(255), cv::FILLED);
}

cv::Mat greyFloat(const cv::Mat& bgr) {
    cv::Mat grey, f;
    if (bgr.channels() == 3)
        cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    else
        grey = bgr;
    grey.convertTo(f, CV_32F);
    return f;
}

float bilinear(const cv::Mat& f, double x, double y) {
    const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    if (x0 < 0 || y0 < 0 || x0 + 1 >= f.cols || y0 + 1 >= f.rows) return std::nanf("");
    const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
    const float* r0 = f.ptr<float>(y0) + x0;
    const float* r1 = f.ptr<float>(y0 + 1) + x0;
    return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
}

// Orders four points TL TR BR BL: start at the smallest x + y, then go round
// the centroid by increasing angle (clockwise on screen, y down).
Quad2 orderCorners(std::array<Eigen::Vector2d, 4> p) {
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (const auto& q : p) c += q / 4;
    std::sort(p.begin(), p.end(), [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
        return std::atan2(a.y() - c.y(), a.x() - c.x()) < std::atan2(b.y() - c.y(), b.x() - c.x());
    });
    size_t tl = 0;
    for (size_t i = 1; i < 4; ++i)
        if (p[i].sum() < p[tl].sum()) tl = i;
    Quad2 out;
    for (size_t i = 0; i < 4; ++i) out[i] = p[(tl + i) % 4];
    return out;
}

// Total-least-squares line through points: unit normal n and offset c with
// n . x = c.
bool fitLine(const std::vector<Eigen::Vector2d>& pts, Eigen::Vector2d* n, double* c) {
    if (pts.size() < 5) return false;
    Eigen::Vector2d m = Eigen::Vector2d::Zero();
    for (const auto& p : pts) m += p;
    m /= static_cast<double>(pts.size());
    Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
    for (const auto& p : pts) S += (p - m) * (p - m).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(S);
    *n = es.eigenvectors().col(0);  // smallest eigenvalue: across the line
    *c = n->dot(m);
    return true;
}

}  // namespace

std::vector<cv::Mat> calibrationPatterns(const CrossGrid& grid) {
    std::vector<cv::Mat> frames;
    frames.emplace_back(grid.height, grid.width, CV_8UC3, cv::Scalar::all(255));
    const auto crosses = [&](auto&& lit) {
        cv::Mat img(grid.height, grid.width, CV_8UC3, cv::Scalar::all(0));
        for (int i = 0; i < grid.count(); ++i)
            if (lit(i)) drawCross(img, grid.centre(i), grid.armPx, grid.thicknessPx);
        return img;
    };
    frames.push_back(crosses([](int) { return true; }));
    for (int b = 0; b < grid.bits(); ++b) frames.push_back(crosses([b](int i) { return ((i >> b) & 1) != 0; }));
    return frames;
}

std::optional<Quad2> detectCardCorners(const cv::Mat& whiteFrame, const CameraModel& camera) {
    if (whiteFrame.empty()) return std::nullopt;
    const cv::Mat f = greyFloat(whiteFrame);
    cv::Mat grey8, bin;
    f.convertTo(grey8, CV_8U);
    cv::threshold(grey8, bin, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
    cv::morphologyEx(bin, bin, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));

    // The largest bright blob that simplifies to a convex quadrilateral.
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    std::sort(contours.begin(), contours.end(), [](const auto& a, const auto& b) {
        return cv::contourArea(a) > cv::contourArea(b);
    });
    std::optional<Quad2> rough;
    for (const auto& contour : contours) {
        if (cv::contourArea(contour) < 400) break;
        std::vector<cv::Point> hull, quad;
        cv::convexHull(contour, hull);
        cv::approxPolyDP(hull, quad, 0.02 * cv::arcLength(hull, true), true);
        if (quad.size() != 4 || !cv::isContourConvex(quad)) continue;
        std::array<Eigen::Vector2d, 4> p;
        for (size_t i = 0; i < 4; ++i) p[i] = Eigen::Vector2d(quad[i].x, quad[i].y);
        rough = orderCorners(p);
        break;
    }
    if (!rough) return std::nullopt;
    cv::Mat linear;
    cv::pow(f / 255.0, kCameraGamma, linear);

    // Sub-pixel edges: along each side's normal, the position where the grey
    // profile crosses half-way between the card and the background. Points
    // near the corners are skipped (two edges meet there). The edge points
    // are undistorted, where the sides are straight, and fitted by lines.
    Eigen::Vector2d lineN[4];
    double lineC[4];
    for (size_t s = 0; s < 4; ++s) {
        const Eigen::Vector2d a = (*rough)[s], b = (*rough)[(s + 1) % 4];
        const Eigen::Vector2d dir = (b - a).normalized();
        const Eigen::Vector2d out(dir.y(), -dir.x());  // clockwise order: outward normal
        std::vector<Eigen::Vector2d> pts;
        const int samples = std::max(10, static_cast<int>((b - a).norm() / 2));
        for (int k = 0; k < samples; ++k) {
            const double u = 0.12 + 0.76 * k / (samples - 1);
            const Eigen::Vector2d p = a + u * (b - a);
            constexpr int kSteps = 49;  // -6 .. +6 px in quarter pixels
            float prof[kSteps];
            bool ok = true;
            for (int j = 0; j < kSteps && ok; ++j) {
                const Eigen::Vector2d q = p + (-6.0 + 0.25 * j) * out;
                prof[j] = bilinear(linear, q.x(), q.y());
                ok = std::isfinite(prof[j]);
            }
            if (!ok) continue;
            const float inside = (prof[0] + prof[1] + prof[2] + prof[3]) / 4;
            const float outside = (prof[kSteps - 1] + prof[kSteps - 2] + prof[kSteps - 3] + prof[kSteps - 4]) / 4;
            if (inside - outside < 0.1f * inside) continue;
            const float level = (inside + outside) / 2;
            // The crossing nearest the rough edge.
            double best = 1e9;
            for (int j = 0; j + 1 < kSteps; ++j) {
                if ((prof[j] - level) * (prof[j + 1] - level) > 0 || prof[j] == prof[j + 1]) continue;
                const double sj = -6.0 + 0.25 * (j + (prof[j] - level) / (prof[j] - prof[j + 1]));
                if (std::abs(sj) < std::abs(best)) best = sj;
            }
            if (std::abs(best) > 5) continue;
            pts.push_back(camera.undistort(p + best * out));
        }
        if (!fitLine(pts, &lineN[s], &lineC[s])) return std::nullopt;
    }
    Quad2 corners;
    for (size_t i = 0; i < 4; ++i) {
        // Corner i joins side i-1 (into it) and side i (out of it).
        const size_t prev = (i + 3) % 4;
        Eigen::Matrix2d A;
        A << lineN[prev].transpose(), lineN[i].transpose();
        if (std::abs(A.determinant()) < 1e-6) return std::nullopt;
        corners[i] = camera.distort(A.inverse() * Eigen::Vector2d(lineC[prev], lineC[i]));
    }
    return corners;
}

std::optional<CardPose> estimateCardPose(const CameraModel& camera, const Quad2& corners,
                                         const Eigen::Vector2d& cardSize) {
    const double w = cardSize.x() / 2, h = cardSize.y() / 2;
    const std::vector<cv::Point3d> object{{-w, -h, 0}, {w, -h, 0}, {w, h, 0}, {-w, h, 0}};
    std::vector<cv::Point2d> image;
    for (const auto& c : corners) image.emplace_back(c.x(), c.y());
    cv::Mat K;
    cv::eigen2cv(camera.K, K);
    const auto& k = camera.distortion;
    const cv::Mat dist = (cv::Mat_<double>(1, 5) << k.k1, k.k2, k.p1, k.p2, k.k3);
    cv::Mat rvec, tvec;
    if (!cv::solvePnP(object, image, K, dist, rvec, tvec, false, cv::SOLVEPNP_IPPE)) return std::nullopt;
    cv::Mat Rm;
    cv::Rodrigues(rvec, Rm);
    CardPose pose;
    cv::cv2eigen(Rm, pose.R);
    cv::cv2eigen(tvec, pose.t);
    if (!(pose.t.z() > 0)) return std::nullopt;
    pose.plane.n = pose.R.col(2);
    pose.plane.d = pose.plane.n.dot(pose.t);
    if (pose.plane.d < 0) {
        pose.plane.n = -pose.plane.n;
        pose.plane.d = -pose.plane.d;
    }
    return pose;
}

std::vector<CrossObservation> detectCrosses(const std::vector<cv::Mat>& frames, const Quad2& cardCorners,
                                            const CrossGrid& grid) {
    std::vector<CrossObservation> out;
    if (frames.size() < static_cast<size_t>(2 + grid.bits())) return out;
    const cv::Mat all = greyFloat(frames[1]);

    // The card's inside, kept clear of its edges so that a cross cut by the
    // edge is not taken (its centroid would be off).
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    for (const auto& c : cardCorners) centre += c / 4;
    std::vector<cv::Point> poly;
    for (const auto& c : cardCorners) {
        const Eigen::Vector2d towards = (centre - c).normalized();
        const Eigen::Vector2d p = c + 4.0 * towards;
        poly.emplace_back(static_cast<int>(std::lround(p.x())), static_cast<int>(std::lround(p.y())));
    }
    cv::Mat mask = cv::Mat::zeros(all.size(), CV_8U);
    cv::fillConvexPoly(mask, poly, cv::Scalar(255));
    if (cv::countNonZero(mask) < 100) return out;

    // Background (the card under ambient light) and cross brightness inside.
    std::vector<float> values;
    for (int y = 0; y < all.rows; ++y)
        for (int x = 0; x < all.cols; ++x)
            if (mask.at<uchar>(y, x)) values.push_back(all.at<float>(y, x));
    std::sort(values.begin(), values.end());
    const float background = values[values.size() / 2];
    const float bright = values[std::min(values.size() - 1, values.size() * 995 / 1000)];
    if (bright - background < 30) return out;
    const float threshold = (background + bright) / 2;

    cv::Mat bin = (all > threshold) & mask;
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(bin, labels, stats, centroids, 8, CV_32S);
    // The mask's border, to drop blobs that reach it.
    cv::Mat inner;
    cv::erode(mask, inner, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));

    std::vector<cv::Mat> bitFrames;
    for (int b = 0; b < grid.bits(); ++b) bitFrames.push_back(greyFloat(frames[static_cast<size_t>(2 + b)]));

    for (int l = 1; l < n; ++l) {
        const int area = stats.at<int>(l, cv::CC_STAT_AREA);
        if (area < 12) continue;
        const int x0 = stats.at<int>(l, cv::CC_STAT_LEFT), y0 = stats.at<int>(l, cv::CC_STAT_TOP);
        const int bw = stats.at<int>(l, cv::CC_STAT_WIDTH), bh = stats.at<int>(l, cv::CC_STAT_HEIGHT);
        // A cross is about as wide as tall and fills a small part of its box.
        if (bw < 4 || bh < 4 || bw > 3 * bh || bh > 3 * bw || area > 0.8 * bw * bh) continue;
        bool inside = true;
        // Weighted centroid of the light above the background over the blob
        // grown by 2 px (the blurred stroke's tails are part of the cross).
        const int gx0 = std::max(0, x0 - 2), gy0 = std::max(0, y0 - 2);
        const int gx1 = std::min(all.cols - 1, x0 + bw + 1), gy1 = std::min(all.rows - 1, y0 + bh + 1);
        double sw = 0, sx = 0, sy = 0, vAll = 0;
        std::vector<double> vBit(static_cast<size_t>(grid.bits()), 0.0);
        int blobPixels = 0;
        for (int y = gy0; y <= gy1 && inside; ++y)
            for (int x = gx0; x <= gx1; ++x) {
                const int lab = labels.at<int>(y, x);
                if (lab == l && !inner.at<uchar>(y, x)) {
                    inside = false;
                    break;
                }
                if (lab != 0 && lab != l) continue;  // a neighbour's pixel
                const double v = all.at<float>(y, x) - background;
                if (v > 0) {
                    sw += v;
                    sx += v * x;
                    sy += v * y;
                }
                if (lab == l) {
                    ++blobPixels;
                    vAll += all.at<float>(y, x);
                    for (size_t b = 0; b < bitFrames.size(); ++b) vBit[b] += bitFrames[b].at<float>(y, x);
                }
            }
        if (!inside || sw <= 0 || blobPixels == 0) continue;
        // Identity: bit b is set when the cross is at least half as bright
        // in bit frame b as in the all-crosses frame (over the background).
        vAll /= blobPixels;
        const double mid = (vAll + background) / 2;
        int index = 0;
        for (size_t b = 0; b < vBit.size(); ++b)
            if (vBit[b] / blobPixels > mid) index |= 1 << b;
        if (index >= grid.count()) continue;
        out.push_back({index, Eigen::Vector2d(sx / sw, sy / sw)});
    }
    // A cross seen twice means a misread bit: drop both.
    std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.index < b.index; });
    std::vector<CrossObservation> unique;
    for (size_t i = 0; i < out.size(); ++i) {
        const bool dupPrev = i > 0 && out[i - 1].index == out[i].index;
        const bool dupNext = i + 1 < out.size() && out[i + 1].index == out[i].index;
        if (!dupPrev && !dupNext) unique.push_back(out[i]);
    }
    return unique;
}

std::optional<ProCamCalibration> calibrateProCam(const CameraModel& camera, const CrossGrid& grid,
                                                 const std::vector<std::vector<cv::Mat>>& captures,
                                                 const Eigen::Vector2d& cardSize) {
    std::vector<Eigen::Vector3d> X;
    std::vector<Eigen::Vector2d> x;
    int poses = 0;
    for (const auto& frames : captures) {
        if (frames.empty()) continue;
        const auto corners = detectCardCorners(frames[0], camera);
        if (!corners) continue;
        const auto pose = estimateCardPose(camera, *corners, cardSize);
        if (!pose) continue;
        const auto crosses = detectCrosses(frames, *corners, grid);
        int used = 0;
        for (const auto& c : crosses) {
            const Eigen::Vector3d ray = camera.ray(c.camera);
            const double s = pose->plane.intersect(Eigen::Vector3d::Zero(), ray);
            if (!(s > 0) || !std::isfinite(s)) continue;
            X.push_back(s * ray);
            x.push_back(grid.centre(c.index));
            ++used;
        }
        if (used > 0) ++poses;
    }
    if (X.size() < 6) return std::nullopt;

    // DLT, then drop gross outliers (a misidentified cross lands tens of
    // pixels away) and fit again: residuals beyond 4 times the robust
    // spread (1.4826 x median), and at least 3 px.
    Eigen::Matrix<double, 3, 4> G = estimateProjectionMatrix(X, x);
    for (int round = 0; round < 3; ++round) {
        std::vector<Eigen::Vector3d> X2;
        std::vector<Eigen::Vector2d> x2;
        for (const size_t i : robustInliers(G, X, x)) {
            X2.push_back(X[i]);
            x2.push_back(x[i]);
        }
        if (X2.size() == X.size() || X2.size() < 6) break;
        X.swap(X2);
        x.swap(x2);
        G = estimateProjectionMatrix(X, x);
    }

    // All points on one plane leave G undetermined (a rank-deficient DLT):
    // check that the points span depth, i.e. are not coplanar.
    const Plane best = fitPlane(X);
    double spread = 0;
    for (const auto& P : X) spread = std::max(spread, std::abs(best.n.dot(P) - best.d));
    if (spread < 1e-3) return std::nullopt;

    const ProjectionDecomposition dec = decomposeProjectionMatrix(G);
    ProCamCalibration result;
    result.pair.camera = camera;
    result.pair.projector.width = grid.width;
    result.pair.projector.height = grid.height;
    result.pair.projector.K = dec.K;
    result.pair.R = dec.R;
    result.pair.t = dec.t;
    result.G = G;
    result.reprojectionRmsPx = reprojectionRms(G, X, x);
    result.points = static_cast<int>(X.size());
    result.poses = poses;
    return result;
}

}  // namespace keystone::vision
