#include "vision/graycode.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace keystone::vision {

int GrayCodeOptions::bits(int extent) const {
    const int half = periodPx / 2;
    const int stripes = (extent + half - 1) / half;
    int b = 1;
    while ((1 << b) < stripes) ++b;
    return b;
}

namespace {

void checkOptions(const GrayCodeOptions& o) {
    if (o.width < 2 || o.height < 2) throw std::invalid_argument("Gray code: projector size must be at least 2x2");
    if (o.periodPx < 4 || o.periodPx % 2 != 0) throw std::invalid_argument("Gray code: period must be even and >= 4");
    if (o.phaseSteps < 3) throw std::invalid_argument("Gray code: at least 3 phase steps");
    if (!(o.gamma > 0)) throw std::invalid_argument("Gray code: gamma must be positive");
}

// The projector value (0..255) that gives linear light `l` (0..1).
uchar encode(double l, double gamma) {
    return cv::saturate_cast<uchar>(255.0 * std::pow(std::clamp(l, 0.0, 1.0), 1.0 / gamma));
}

// Frames for one axis: `pos(x, y)` is the coordinate coded (x for columns).
template <class Pos>
void axisPatterns(const GrayCodeOptions& o, int extent, Pos pos, std::vector<cv::Mat>* out) {
    const int half = o.periodPx / 2;
    const int bits = o.bits(extent);
    for (int b = 0; b < bits; ++b) {
        cv::Mat on(o.height, o.width, CV_8UC3), off(o.height, o.width, CV_8UC3);
        for (int y = 0; y < o.height; ++y)
            for (int x = 0; x < o.width; ++x) {
                const int s = pos(x, y) / half;
                const int g = s ^ (s >> 1);
                const bool lit = ((g >> (bits - 1 - b)) & 1) != 0;
                on.at<cv::Vec3b>(y, x) = cv::Vec3b::all(lit ? 255 : 0);
                off.at<cv::Vec3b>(y, x) = cv::Vec3b::all(lit ? 0 : 255);
            }
        out->push_back(on);
        out->push_back(off);
    }
    for (int k = 0; k < o.phaseSteps; ++k) {
        cv::Mat f(o.height, o.width, CV_8UC3);
        const double shift = 2 * std::numbers::pi * k / o.phaseSteps;
        for (int y = 0; y < o.height; ++y)
            for (int x = 0; x < o.width; ++x) {
                const double l = 0.5 + 0.5 * std::cos(2 * std::numbers::pi * pos(x, y) / o.periodPx - shift);
                f.at<cv::Vec3b>(y, x) = cv::Vec3b::all(encode(l, o.gamma));
            }
        out->push_back(f);
    }
}

struct AxisResult {
    cv::Mat coord;   // CV_32F, NaN where not decoded
    cv::Mat weight;  // CV_32F
};

// One axis decoded from `grey` (8-bit) and `linear` (8-bit value -> linear
// light), its frames starting at `first`.
AxisResult decodeAxis(const GrayCodeOptions& o, int extent, const std::vector<cv::Mat>& grey,
                      const std::vector<float>& linear, size_t first, const cv::Mat& valid,
                      const GrayCodeDecodeOptions& d) {
    const int half = o.periodPx / 2;
    const int bits = o.bits(extent);
    const size_t phase0 = first + 2 * static_cast<size_t>(bits);
    const int n = o.phaseSteps;
    std::vector<double> c(static_cast<size_t>(n)), s(static_cast<size_t>(n));
    for (int k = 0; k < n; ++k) {
        c[static_cast<size_t>(k)] = std::cos(2 * std::numbers::pi * k / n);
        s[static_cast<size_t>(k)] = std::sin(2 * std::numbers::pi * k / n);
    }
    const int rows = grey[0].rows, cols = grey[0].cols;
    AxisResult r{cv::Mat(rows, cols, CV_32F, cv::Scalar(std::numeric_limits<float>::quiet_NaN())),
                 cv::Mat::zeros(rows, cols, CV_32F)};
    const double exponent = 2 * (o.gamma - 1) / o.gamma;
    std::vector<const uchar*> bitRows(2 * static_cast<size_t>(bits)), phaseRows(static_cast<size_t>(n));
    for (int y = 0; y < rows; ++y) {
        for (size_t i = 0; i < bitRows.size(); ++i) bitRows[i] = grey[first + i].ptr<uchar>(y);
        for (size_t k = 0; k < phaseRows.size(); ++k) phaseRows[k] = grey[phase0 + k].ptr<uchar>(y);
        const uchar* white = grey[0].ptr<uchar>(y);
        const uchar* black = grey[1].ptr<uchar>(y);
        const uchar* ok = valid.ptr<uchar>(y);
        float* coordRow = r.coord.ptr<float>(y);
        float* weightRow = r.weight.ptr<float>(y);
        for (int x = 0; x < cols; ++x) {
            if (!ok[x]) continue;
            int g = 0;
            for (size_t b = 0; b < static_cast<size_t>(bits); ++b)
                g = (g << 1) | (bitRows[2 * b][x] > bitRows[2 * b + 1][x] ? 1 : 0);
            int stripe = 0;  // Gray to binary
            for (int v = g; v; v >>= 1) stripe ^= v;
            double sc = 0, ss = 0, mean = 0;
            for (size_t k = 0; k < static_cast<size_t>(n); ++k) {
                const double v = linear[phaseRows[k][x]];
                sc += v * c[k];
                ss += v * s[k];
                mean += v;
            }
            mean /= n;
            const double modulation = 2.0 / n * std::hypot(sc, ss);
            const double range = linear[white[x]] - linear[black[x]];
            if (!(range > 0) || modulation < d.minModulation * range) continue;
            double phase = std::atan2(ss, sc) / (2 * std::numbers::pi) * o.periodPx;
            if (phase < 0) phase += o.periodPx;
            const double centre = stripe * half + 0.5 * (half - 1);
            const double coord = phase + o.periodPx * std::round((centre - phase) / o.periodPx);
            if (coord < -0.5 || coord > extent - 0.5) continue;
            coordRow[x] = static_cast<float>(coord);
            // Sensor noise of sigma in 8-bit values is gamma * l^((gamma - 1) / gamma)
            // * sigma / 255 in linear light; the phase's error is that over the
            // modulation.
            weightRow[x] =
                static_cast<float>(modulation * modulation / std::max(1e-6, std::pow(std::max(mean, 1e-6), exponent)));
        }
    }
    return r;
}

}  // namespace

std::vector<cv::Mat> grayCodePatterns(const GrayCodeOptions& o) {
    checkOptions(o);
    std::vector<cv::Mat> out;
    out.push_back(cv::Mat(o.height, o.width, CV_8UC3, cv::Scalar::all(255)));
    out.push_back(cv::Mat::zeros(o.height, o.width, CV_8UC3));
    axisPatterns(o, o.width, [](int x, int) { return x; }, &out);
    axisPatterns(o, o.height, [](int, int y) { return y; }, &out);
    return out;
}

ProjectorCoordinates decodeGrayCode(const std::vector<cv::Mat>& frames, const GrayCodeOptions& o,
                                    const GrayCodeDecodeOptions& d) {
    checkOptions(o);
    if (frames.size() != static_cast<size_t>(o.frameCount()))
        throw std::invalid_argument("Gray code: " + std::to_string(frames.size()) + " frames, the sequence has " +
                                    std::to_string(o.frameCount()));
    // The frames as 8-bit grey (36 of them at 640x480: 11 MB), and what
    // each value is in linear light.
    std::vector<cv::Mat> grey;
    std::vector<float> linear(256);
    for (int v = 0; v < 256; ++v) linear[static_cast<size_t>(v)] = static_cast<float>(std::pow(v / 255.0, o.gamma));
    for (const cv::Mat& f : frames) {
        if (f.empty() || f.size() != frames[0].size() || f.depth() != CV_8U)
            throw std::invalid_argument("Gray code: frames must be 8-bit and all the same size");
        cv::Mat g8;
        if (f.channels() == 3)
            cv::cvtColor(f, g8, cv::COLOR_BGR2GRAY);
        else
            g8 = f;
        grey.push_back(g8);
    }
    cv::Mat contrast;
    cv::subtract(grey[0], grey[1], contrast, cv::noArray(), CV_32F);
    const cv::Mat valid = contrast >= d.minContrast;
    const size_t rowsFirst = 2 + 2 * static_cast<size_t>(o.columnBits()) + static_cast<size_t>(o.phaseSteps);
    const AxisResult ax = decodeAxis(o, o.width, grey, linear, 2, valid, d);
    const AxisResult ay = decodeAxis(o, o.height, grey, linear, rowsFirst, valid, d);
    ProjectorCoordinates out{ax.coord, ay.coord, cv::min(ax.weight, ay.weight)};
    const cv::Mat undecoded = (out.weight <= 0) | (ax.coord != ax.coord) | (ay.coord != ay.coord);
    out.x.setTo(std::numeric_limits<float>::quiet_NaN(), undecoded);
    out.y.setTo(std::numeric_limits<float>::quiet_NaN(), undecoded);
    out.weight.setTo(0, undecoded);
    return out;
}

namespace {

// Similarity that moves the points' weighted centroid to the origin and
// their mean distance from it to sqrt(2) (Hartley's normalisation).
Eigen::Matrix3d normaliser(const std::vector<Eigen::Vector2d>& p, const std::vector<double>& w) {
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    double sw = 0;
    for (size_t i = 0; i < p.size(); ++i) {
        c += w[i] * p[i];
        sw += w[i];
    }
    c /= sw;
    double dist = 0;
    for (size_t i = 0; i < p.size(); ++i) dist += w[i] * (p[i] - c).norm();
    const double s = std::sqrt(2.0) / std::max(1e-12, dist / sw);
    Eigen::Matrix3d T;
    T << s, 0, -s * c.x(), 0, s, -s * c.y(), 0, 0, 1;
    return T;
}

// Weighted normalised DLT: the homography taking a[i] to b[i].
Eigen::Matrix3d weightedDlt(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b,
                            const std::vector<double>& w) {
    const Eigen::Matrix3d Ta = normaliser(a, w), Tb = normaliser(b, w);
    Eigen::Matrix<double, 9, 9> M = Eigen::Matrix<double, 9, 9>::Zero();
    for (size_t i = 0; i < a.size(); ++i) {
        const Eigen::Vector3d p = Ta * a[i].homogeneous();
        const Eigen::Vector3d q = Tb * b[i].homogeneous();
        Eigen::Matrix<double, 9, 1> r1, r2;
        r1 << -p.x(), -p.y(), -1, 0, 0, 0, q.x() * p.x(), q.x() * p.y(), q.x();
        r2 << 0, 0, 0, -p.x(), -p.y(), -1, q.y() * p.x(), q.y() * p.y(), q.y();
        M += w[i] * (r1 * r1.transpose() + r2 * r2.transpose());
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> es(M);
    const Eigen::Matrix<double, 9, 1> h = es.eigenvectors().col(0);
    Eigen::Matrix3d Hn;
    Hn << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
    return Tb.inverse() * Hn * Ta;
}

Eigen::Vector2d apply(const Eigen::Matrix3d& H, const Eigen::Vector2d& p) {
    const Eigen::Vector3d q = H * p.homogeneous();
    return q.head<2>() / q.z();
}

}  // namespace

std::vector<std::optional<Eigen::Vector2d>> cornersInProjector(const ProjectorCoordinates& coords,
                                                               const CameraModel& camera,
                                                               const std::vector<Eigen::Vector2d>& corners,
                                                               cv::Size inner, const LocalHomographyOptions& o) {
    if (static_cast<int>(corners.size()) != inner.area())
        throw std::invalid_argument("cornersInProjector: corner count does not match the board");
    std::vector<std::optional<Eigen::Vector2d>> out(corners.size());
    const int cols = coords.x.cols, rows = coords.x.rows;
    for (int j = 0; j < inner.height; ++j)
        for (int i = 0; i < inner.width; ++i) {
            const size_t k = static_cast<size_t>(j * inner.width + i);
            double spacing = std::numeric_limits<double>::infinity();
            const auto neighbour = [&](int ni, int nj) {
                if (ni < 0 || nj < 0 || ni >= inner.width || nj >= inner.height) return;
                spacing = std::min(spacing, (corners[static_cast<size_t>(nj * inner.width + ni)] - corners[k]).norm());
            };
            neighbour(i - 1, j);
            neighbour(i + 1, j);
            neighbour(i, j - 1);
            neighbour(i, j + 1);
            if (!std::isfinite(spacing)) continue;
            const double r = o.windowFraction * spacing;
            const int x0 = std::max(0, static_cast<int>(std::ceil(corners[k].x() - r)));
            const int x1 = std::min(cols - 1, static_cast<int>(std::floor(corners[k].x() + r)));
            const int y0 = std::max(0, static_cast<int>(std::ceil(corners[k].y() - r)));
            const int y1 = std::min(rows - 1, static_cast<int>(std::floor(corners[k].y() + r)));
            std::vector<Eigen::Vector2d> a, b;
            std::vector<double> w;
            for (int y = y0; y <= y1; ++y)
                for (int x = x0; x <= x1; ++x) {
                    const float wt = coords.weight.at<float>(y, x);
                    if (!(wt > 0)) continue;
                    a.push_back(camera.undistort(Eigen::Vector2d(x, y)));
                    b.emplace_back(coords.x.at<float>(y, x), coords.y.at<float>(y, x));
                    w.push_back(wt);
                }
            if (static_cast<int>(a.size()) < o.minPixels) continue;
            Eigen::Matrix3d H = weightedDlt(a, b, w);
            for (int pass = 0; pass < 2; ++pass) {
                std::vector<double> res(a.size());
                for (size_t p = 0; p < a.size(); ++p) res[p] = (apply(H, a[p]) - b[p]).norm();
                std::vector<double> sorted = res;
                std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
                // The median of a 2D Gaussian error's length is 1.1774 sigma.
                const double limit = std::max(0.05, o.rejectSigma * sorted[sorted.size() / 2] / 1.1774);
                std::vector<Eigen::Vector2d> ka, kb;
                std::vector<double> kw;
                for (size_t p = 0; p < a.size(); ++p)
                    if (res[p] <= limit) {
                        ka.push_back(a[p]);
                        kb.push_back(b[p]);
                        kw.push_back(w[p]);
                    }
                if (static_cast<int>(ka.size()) < o.minPixels) break;
                H = weightedDlt(ka, kb, kw);
                if (ka.size() == a.size()) break;
                a = std::move(ka);
                b = std::move(kb);
                w = std::move(kw);
            }
            out[k] = apply(H, camera.undistort(corners[k]));
        }
    return out;
}

}  // namespace keystone::vision
