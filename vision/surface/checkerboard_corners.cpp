// Corner candidates: the cheap first pass, Sun et al.'s ring test, the
// clustering of the pixels that pass, and the sub-pixel refinement.
//
// First pass: at half resolution, a checkerboard corner is a saddle of the
// smoothed intensity, where the Hessian's determinant is strongly negative.
// Divided by the local variance the response no longer depends on the
// contrast (dim corners under vignetting count as much as bright ones); its
// local maxima above a threshold are the seeds. Only the full-resolution
// pixels around the seeds get the ring test, which is what decides.
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <numeric>
#include <opencv2/imgproc.hpp>

#include "vision/surface/checkerboard_detail.hpp"

namespace keystone::vision::surface::detail {

namespace {

// Integer offsets of a ring of radius r, in angular order.
struct Ring {
    std::vector<cv::Point> offsets;
};

const Ring& ring(int r) {
    static const std::array<Ring, 16> kRings = [] {
        std::array<Ring, 16> rings;
        for (int radius = 1; radius < 16; ++radius) {
            const int n = 8 * radius;
            for (int k = 0; k < n; ++k) {
                const double a = 2 * std::numbers::pi * k / n;
                rings[static_cast<size_t>(radius)].offsets.emplace_back(static_cast<int>(std::lround(radius * std::cos(a))),
                                                                        static_cast<int>(std::lround(radius * std::sin(a))));
            }
        }
        return rings;
    }();
    return kRings[static_cast<size_t>(std::clamp(r, 1, 15))];
}

// One ring: contrast when it passes, 0 otherwise.
double ringContrast(const cv::Mat& img, int x, int y, int r, double minContrast) {
    const auto& off = ring(r).offsets;
    const int n = static_cast<int>(off.size());
    std::array<int, 128> v;  // NOLINT: written before read
    int lo = 255, hi = 0, sum = 0;
    const uchar* centre0 = img.ptr<uchar>(y) + x;
    const auto step = static_cast<ptrdiff_t>(img.step[0]);
    for (int k = 0; k < n; ++k) {
        v[static_cast<size_t>(k)] = centre0[off[static_cast<size_t>(k)].y * step + off[static_cast<size_t>(k)].x];
        lo = std::min(lo, v[static_cast<size_t>(k)]);
        hi = std::max(hi, v[static_cast<size_t>(k)]);
        sum += v[static_cast<size_t>(k)];
    }
    if (hi - lo < minContrast) return 0;
    const double threshold = 0.5 * (static_cast<double>(sum) / n + 0.5 * (lo + hi));
    std::array<bool, 128> bright;  // NOLINT: written before read
    int nBright = 0;
    double sumBright = 0, sumDark = 0;
    for (int k = 0; k < n; ++k) {
        bright[static_cast<size_t>(k)] = v[static_cast<size_t>(k)] > threshold;
        if (bright[static_cast<size_t>(k)]) {
            ++nBright;
            sumBright += v[static_cast<size_t>(k)];
        } else {
            sumDark += v[static_cast<size_t>(k)];
        }
    }
    if (nBright < n / 4 || nBright > n - n / 4) return 0;
    // Four transitions around the ring, each arc at least a tenth of it (a
    // thin line crossing the ring makes four transitions too, with short
    // dark arcs).
    int transitions = 0, start = -1;
    for (int k = 0; k < n; ++k)
        if (bright[static_cast<size_t>(k)] != bright[static_cast<size_t>((k + 1) % n)]) {
            ++transitions;
            if (start < 0) start = k + 1;
        }
    if (transitions != 4) return 0;
    int run = 0;
    for (int k = 0; k < n; ++k) {
        const int a = (start + k) % n, b = (start + k + 1) % n;
        ++run;
        if (bright[static_cast<size_t>(a)] != bright[static_cast<size_t>(b)]) {
            if (run < std::max(2, n / 10)) return 0;
            run = 0;
        }
    }
    // Central symmetry: the opposite point is of the same colour.
    int same = 0;
    for (int k = 0; k < n / 2; ++k) same += bright[static_cast<size_t>(k)] == bright[static_cast<size_t>(k + n / 2)];
    if (same < (n / 2) * 3 / 4) return 0;
    const double meanBright = sumBright / nBright, meanDark = sumDark / (n - nBright);
    const double contrast = meanBright - meanDark;
    if (contrast < minContrast) return 0;
    // At a corner the centre lies half-way between bright and dark (on a
    // dark or bright line it is as dark or as bright as the line).
    const double centre = img.at<uchar>(y, x);
    if (std::abs(centre - 0.5 * (meanBright + meanDark)) > 0.3 * contrast) return 0;
    return contrast;
}

}  // namespace

double ringTest(const cv::Mat& smooth, int x, int y, const CheckerboardOptions& o) {
    const int rmax = std::clamp(o.maxRadius, 1, 15), rmin = std::clamp(o.minRadius, 1, rmax);
    if (x < rmax || y < rmax || x >= smooth.cols - rmax || y >= smooth.rows - rmax) return 0;
    const std::array<int, 3> radii{rmin, (rmin + rmax + 1) / 2, rmax};
    int passed = 0;
    double contrast = 0;
    for (size_t k = 0; k < radii.size(); ++k) {
        const double c = ringContrast(smooth, x, y, radii[k], o.minContrast);
        if (c > 0) {
            ++passed;
            contrast += c;
        } else if (static_cast<int>(k + 1) - passed >= 2) {
            return 0;  // two rings failed: the third cannot save it
        }
    }
    return passed >= 2 ? contrast / passed : 0;
}

std::vector<Candidate> findCandidates(const cv::Mat& smooth, const CheckerboardOptions& o, int expected) {
    // First pass at half resolution.
    cv::Mat half;
    cv::pyrDown(smooth, half);
    cv::Mat f;
    half.convertTo(f, CV_32F);
    cv::GaussianBlur(f, f, cv::Size(5, 5), 1.0);
    cv::Mat dxx, dyy, dxy;
    cv::Sobel(f, dxx, CV_32F, 2, 0, 3);
    cv::Sobel(f, dyy, CV_32F, 0, 2, 3);
    cv::Sobel(f, dxy, CV_32F, 1, 1, 3);
    cv::Mat mean, meanSq;
    cv::boxFilter(f, mean, CV_32F, cv::Size(7, 7));
    cv::boxFilter(f.mul(f), meanSq, CV_32F, cv::Size(7, 7));
    cv::Mat response(f.size(), CV_32F, cv::Scalar(0));
    const auto minVar = static_cast<float>(0.25 * o.minContrast * o.minContrast * 0.25);
    for (int y = 0; y < f.rows; ++y) {
        const float* a = dxx.ptr<float>(y);
        const float* b = dyy.ptr<float>(y);
        const float* c = dxy.ptr<float>(y);
        const float* m = mean.ptr<float>(y);
        const float* m2 = meanSq.ptr<float>(y);
        float* r = response.ptr<float>(y);
        for (int x = 0; x < f.cols; ++x) {
            const float var = m2[x] - m[x] * m[x];
            const float det = c[x] * c[x] - a[x] * b[x];
            r[x] = var > minVar && det > 0 ? det / var : 0;
        }
    }
    cv::Mat dilated;
    cv::dilate(response, dilated, cv::Mat());
    constexpr float kSeed = 0.02f;
    const int margin = std::clamp(o.maxRadius, 1, 15) + 1;

    // Seeds: the local maxima above the threshold, only the strongest few
    // times the expected corner count (the textured background's saddles
    // are many but weaker than the board's, once contrast is divided out).
    struct Seed {
        float r;
        int x, y;
    };
    std::vector<Seed> seeds;
    for (int y = 1; y < f.rows - 1; ++y) {
        const float* r = response.ptr<float>(y);
        const float* d = dilated.ptr<float>(y);
        for (int x = 1; x < f.cols - 1; ++x)
            if (r[x] > kSeed && r[x] >= d[x]) seeds.push_back({r[x], x, y});
    }
    const size_t keep = static_cast<size_t>(std::max(64, 6 * expected + 64));
    if (seeds.size() > keep) {
        std::nth_element(seeds.begin(), seeds.begin() + static_cast<ptrdiff_t>(keep), seeds.end(),
                         [](const Seed& a, const Seed& b) { return a.r > b.r; });
        seeds.resize(keep);
    }

    std::vector<Candidate> raw;
    for (const Seed& s : seeds) {
        // Ring test on the full-resolution pixels around the seed: the
        // four nearest first (a seed none of them confirms is dropped: most
        // seeds in a textured background end there), then the ring of
        // twelve around them until two have passed.
        static constexpr int kOrder[16][2] = {{0, 0}, {1, 0}, {0, 1}, {1, 1}, {-1, 0}, {2, 0}, {-1, 1}, {2, 1},
                                              {0, -1}, {1, -1}, {0, 2}, {1, 2}, {-1, -1}, {2, -1}, {-1, 2}, {2, 2}};
        const int fx = 2 * s.x, fy = 2 * s.y;
        double sx = 0, sy = 0, sc = 0;
        int passed = 0;
        for (int k = 0; k < 16 && passed < 2; ++k) {
            if (passed == 0 && (k == 8 || (k == 4 && s.r < 5 * kSeed))) break;
            const int px = fx + kOrder[k][0], py = fy + kOrder[k][1];
            if (px < margin || py < margin || px >= smooth.cols - margin || py >= smooth.rows - margin) continue;
            const double c = ringTest(smooth, px, py, o);
            if (c <= 0) continue;
            sx += px;
            sy += py;
            sc += c;
            ++passed;
        }
        if (passed >= 2) raw.push_back({cv::Point2d(sx / passed, sy / passed), sc / passed});
    }

    // Clustering: candidates closer than a few pixels are one corner.
    const double merge2 = 4.0 * 4.0;
    std::vector<int> parent(raw.size());
    std::iota(parent.begin(), parent.end(), 0);
    const auto find = [&](int i) {
        while (parent[static_cast<size_t>(i)] != i) i = parent[static_cast<size_t>(i)] = parent[static_cast<size_t>(parent[static_cast<size_t>(i)])];
        return i;
    };
    std::vector<int> order(raw.size());
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) { return raw[static_cast<size_t>(a)].p.x < raw[static_cast<size_t>(b)].p.x; });
    for (size_t a = 0; a < order.size(); ++a)
        for (size_t b = a + 1; b < order.size(); ++b) {
            const cv::Point2d d = raw[static_cast<size_t>(order[b])].p - raw[static_cast<size_t>(order[a])].p;
            if (d.x * d.x > merge2) break;
            if (d.x * d.x + d.y * d.y <= merge2) parent[static_cast<size_t>(find(order[a]))] = find(order[b]);
        }
    std::vector<Candidate> merged;
    std::vector<int> slot(raw.size(), -1), count;
    for (size_t i = 0; i < raw.size(); ++i) {
        const int root = find(static_cast<int>(i));
        int& s = slot[static_cast<size_t>(root)];
        if (s < 0) {
            s = static_cast<int>(merged.size());
            merged.push_back({cv::Point2d(0, 0), 0});
            count.push_back(0);
        }
        Candidate& m = merged[static_cast<size_t>(s)];
        m.p += raw[i].p * raw[i].contrast;
        m.contrast += raw[i].contrast;
        ++count[static_cast<size_t>(s)];
    }
    for (size_t i = 0; i < merged.size(); ++i) {
        merged[i].p *= 1.0 / merged[i].contrast;
        merged[i].contrast /= count[i];
    }
    return merged;
}

bool refineCorner(const cv::Mat& gx, const cv::Mat& gy, int half, cv::Point2d& p) {
    if (half < 1 || half > 31) return false;
    const cv::Point2d start = p;
    const double sigma2 = 2.0 * (0.6 * half) * (0.6 * half);
    for (int it = 0; it < 12; ++it) {
        const int cx = static_cast<int>(std::lround(p.x)), cy = static_cast<int>(std::lround(p.y));
        if (cx - half < 0 || cy - half < 0 || cx + half >= gx.cols || cy + half >= gx.rows) return false;
        // The Gaussian weight is separable: one exponential per row and column.
        std::array<double, 64> wx, wy;  // NOLINT: written before read
        for (int k = -half; k <= half; ++k) {
            const double dx = cx + k - p.x, dy = cy + k - p.y;
            wx[static_cast<size_t>(k + half)] = std::exp(-dx * dx / sigma2);
            wy[static_cast<size_t>(k + half)] = std::exp(-dy * dy / sigma2);
        }
        double a = 0, b = 0, c = 0, bx = 0, by = 0;
        for (int y = cy - half; y <= cy + half; ++y) {
            const float* rx = gx.ptr<float>(y);
            const float* ry = gy.ptr<float>(y);
            const double wRow = wy[static_cast<size_t>(y - cy + half)];
            for (int x = cx - half; x <= cx + half; ++x) {
                const double w = wRow * wx[static_cast<size_t>(x - cx + half)];
                const double u = rx[x], v = ry[x];
                const double uu = w * u * u, uv = w * u * v, vv = w * v * v;
                a += uu;
                b += uv;
                c += vv;
                bx += uu * x + uv * y;
                by += uv * x + vv * y;
            }
        }
        const double det = a * c - b * b;
        if (!(det > 1e-9 * (a + c) * (a + c))) return false;
        const cv::Point2d next((c * bx - b * by) / det, (a * by - b * bx) / det);
        const double step = std::hypot(next.x - p.x, next.y - p.y);
        p = next;
        if (std::hypot(p.x - start.x, p.y - start.y) > half) return false;
        if (step < 0.005) break;
    }
    return true;
}

}  // namespace keystone::vision::surface::detail
