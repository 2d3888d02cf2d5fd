// Corner candidates: the cheap first pass, the screen at half resolution,
// Sun et al.'s ring test, and the clustering of the pixels that pass.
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
#include <cstdint>
#include <cstring>
#include <numbers>
#include <numeric>
#include <opencv2/imgproc.hpp>

#include "vision/surface/checkerboard_detail.hpp"

namespace keystone::vision::surface::detail {

namespace {

constexpr float kSeed = 0.02f;

// Integer offsets of a ring of radius r, in angular order.
struct Ring {
    int n = 0;
    std::array<int, 128> dx{}, dy{};
};

const Ring& ring(int r) {
    static const std::array<Ring, 16> kRings = [] {
        std::array<Ring, 16> rings;
        for (int radius = 1; radius < 16; ++radius) {
            Ring& entry = rings[static_cast<size_t>(radius)];
            entry.n = 8 * radius;
            for (int k = 0; k < entry.n; ++k) {
                const double a = 2 * std::numbers::pi * k / entry.n;
                entry.dx[static_cast<size_t>(k)] = static_cast<int>(std::lround(radius * std::cos(a)));
                entry.dy[static_cast<size_t>(k)] = static_cast<int>(std::lround(radius * std::sin(a)));
            }
        }
        return rings;
    }();
    return kRings[static_cast<size_t>(std::clamp(r, 1, 15))];
}

// One ring: contrast when it passes (and `mid`, the level half-way between
// its bright and dark arcs), 0 otherwise. It runs some fifteen hundred
// times per photograph, mostly on seeds of the background that fail: the
// values are gathered once, and each test after is a loop without branches
// over them (so that it vectorises), the cheapest first.
double ringContrast(const cv::Mat& img, int x, int y, int r, double minContrast, double& mid) {
    const Ring& points = ring(r);
    const int n = points.n;
    std::array<int, 128> v;  // NOLINT: written before read
    const uchar* centre0 = img.ptr<uchar>(y) + x;
    const int step = static_cast<int>(img.step[0]);
    for (int k = 0; k < n; ++k)
        v[static_cast<size_t>(k)] = centre0[points.dy[static_cast<size_t>(k)] * step + points.dx[static_cast<size_t>(k)]];
    int lo = 255, hi = 0, sum = 0;
    for (int k = 0; k < n; ++k) {
        const int value = v[static_cast<size_t>(k)];
        lo = std::min(lo, value);
        hi = std::max(hi, value);
        sum += value;
    }
    if (hi - lo < minContrast) return 0;
    // Bright: above the threshold half-way between the ring's mean and its
    // mid-range, 0.5 (sum / n + (lo + hi) / 2), in integers times 4n.
    const int threshold4n = 2 * sum + n * (lo + hi);
    std::array<int, 129> bright;  // NOLINT: written before read; bright[n] = bright[0]
    int nBright = 0, sumBright = 0;
    for (int k = 0; k < n; ++k) {
        const int b = 4 * n * v[static_cast<size_t>(k)] > threshold4n;
        bright[static_cast<size_t>(k)] = b;
        nBright += b;
        sumBright += b * v[static_cast<size_t>(k)];
    }
    if (nBright < n / 4 || nBright > n - n / 4) return 0;
    // Four transitions around the ring, each arc at least a tenth of it (a
    // thin line crossing the ring makes four transitions too, with short
    // dark arcs).
    bright[static_cast<size_t>(n)] = bright[0];
    int transitions = 0;
    for (int k = 0; k < n; ++k) transitions += bright[static_cast<size_t>(k)] ^ bright[static_cast<size_t>(k + 1)];
    if (transitions != 4) return 0;
    // t[i]: the last index before the i-th transition.
    std::array<int, 4> t{};
    for (int k = 0, i = 0; k < n; ++k)
        if (bright[static_cast<size_t>(k)] != bright[static_cast<size_t>(k + 1)]) t[static_cast<size_t>(i++)] = k;
    const int minArc = std::max(2, n / 10);
    if (t[1] - t[0] < minArc || t[2] - t[1] < minArc || t[3] - t[2] < minArc || n - t[3] + t[0] < minArc) return 0;
    // Central symmetry: the opposite point is of the same colour.
    int same = 0;
    for (int k = 0; k < n / 2; ++k) same += bright[static_cast<size_t>(k)] == bright[static_cast<size_t>(k + n / 2)];
    if (same < (n / 2) * 3 / 4) return 0;
    const double meanBright = static_cast<double>(sumBright) / nBright;
    const double meanDark = static_cast<double>(sum - sumBright) / (n - nBright);
    const double contrast = meanBright - meanDark;
    if (contrast < minContrast) return 0;
    // At a corner the centre lies half-way between bright and dark (on a
    // dark or bright line it is as dark or as bright as the line).
    const double centre = centre0[0];
    mid = 0.5 * (meanBright + meanDark);
    if (std::abs(centre - mid) > 0.3 * contrast) return 0;
    return contrast;
}

// The saddle strength of the first pass: the Hessian's negative
// determinant (3 x 3 Sobel second derivatives of `f`), 0 where the point is
// no saddle and on the one-pixel border. One pass over the rows, no
// derivative images.
void saddleDeterminant(const cv::Mat& f, cv::Mat& out) {
    out.create(f.size(), CV_32F);
    out.row(0).setTo(0);
    out.row(f.rows - 1).setTo(0);
    for (int y = 1; y < f.rows - 1; ++y) {
        const float* __restrict f0 = f.ptr<float>(y - 1);
        const float* __restrict f1 = f.ptr<float>(y);
        const float* __restrict f2 = f.ptr<float>(y + 1);
        float* __restrict r = out.ptr<float>(y);
        r[0] = r[f.cols - 1] = 0;
        for (int x = 1; x < f.cols - 1; ++x) {
            const float s0 = f0[x - 1] + f0[x + 1], s1 = f1[x - 1] + f1[x + 1], s2 = f2[x - 1] + f2[x + 1];
            const float dxx = (s0 - 2 * f0[x]) + 2 * (s1 - 2 * f1[x]) + (s2 - 2 * f2[x]);
            const float dyy = (s0 + 2 * f0[x]) - 2 * (s1 + 2 * f1[x]) + (s2 + 2 * f2[x]);
            const float dxy = (f2[x + 1] - f2[x - 1]) - (f0[x + 1] - f0[x - 1]);
            const float det = dxy * dxy - dxx * dyy;
            r[x] = det > 0.0f ? det : 0.0f;  // a select, so that the loop vectorises
        }
    }
}

}  // namespace

bool ringScreen(const cv::Mat& img, int x, int y, const CheckerboardOptions& o) {
    const int rmax = std::clamp(o.maxRadius, 1, 15), rmin = std::clamp(o.minRadius, 1, rmax);
    if (x < rmax || y < rmax || x >= img.cols - rmax || y >= img.rows - rmax) return false;
    double mid = 0;
    for (const int r : {(rmin + rmax + 1) / 2, rmax, rmin})
        if (ringContrast(img, x, y, r, o.minContrast, mid) > 0) return true;
    return false;
}

double ringTest(const cv::Mat& smooth, int x, int y, const CheckerboardOptions& o, double* mid) {
    const int rmax = std::clamp(o.maxRadius, 1, 15), rmin = std::clamp(o.minRadius, 1, rmax);
    if (x < rmax || y < rmax || x >= smooth.cols - rmax || y >= smooth.rows - rmax) return 0;
    const std::array<int, 3> radii{rmin, (rmin + rmax + 1) / 2, rmax};
    int passed = 0;
    double contrast = 0, midSum = 0;
    for (size_t k = 0; k < radii.size(); ++k) {
        double ringMid = 0;
        const double c = ringContrast(smooth, x, y, radii[k], o.minContrast, ringMid);
        if (c > 0) {
            ++passed;
            contrast += c;
            midSum += ringMid;
        } else if (static_cast<int>(k + 1) - passed >= 2) {
            return 0;  // two rings failed: the third cannot save it
        }
    }
    if (passed < 2) return 0;
    if (mid) *mid = midSum / passed;
    return contrast / passed;
}

std::vector<Seed> findSeeds(const cv::Mat& half, Workspace& ws, const CheckerboardOptions& o, int expected, int perCorner) {
    cv::Mat& f = ws.f;
    half.convertTo(f, CV_32F);
    cv::GaussianBlur(f, f, cv::Size(5, 5), 1.0);
    saddleDeterminant(f, ws.response);
    const cv::Mat& det = ws.response;
    // The local variance of f over 7 x 7, only where it is needed (at the
    // local maxima of the determinant), from the integral images.
    cv::integral(f, ws.sum, ws.sqSum, CV_64F, CV_64F);
    const double minVar = 0.25 * o.minContrast * o.minContrast * 0.25;
    const auto minDet = static_cast<float>(kSeed * minVar);
    const auto variance = [&](int x, int y) {
        const auto box = [&](const cv::Mat& s) {
            return s.at<double>(y + 4, x + 4) - s.at<double>(y - 3, x + 4) - s.at<double>(y + 4, x - 3) + s.at<double>(y - 3, x - 3);
        };
        const double mean = box(ws.sum) / 49;
        return box(ws.sqSum) / 49 - mean * mean;
    };

    // Seeds: the local maxima (3 x 3) of the determinant whose response,
    // the determinant over the variance, is above the threshold (divided by
    // the variance, it no longer depends on the contrast); only the
    // strongest few times the expected corner count (the textured
    // background's saddles are many but weaker than the board's). Seeds
    // within 3 px of the border could pass no ring test at full resolution.
    std::vector<Seed> seeds;
    // Per row, a mask of the local maxima (compares and selects, so the loop
    // vectorises), then a scan of the mask eight bytes at a time: maxima are
    // a few percent of the pixels, and a branch per pixel mispredicts.
    std::vector<uint8_t> isMax(static_cast<size_t>(f.cols) + 8, 0);
    for (int y = 3; y < f.rows - 4; ++y) {
        const float* __restrict r0 = det.ptr<float>(y - 1);
        const float* __restrict r = det.ptr<float>(y);
        const float* __restrict r2 = det.ptr<float>(y + 1);
        uint8_t* __restrict m = isMax.data();
        for (int x = 3; x < f.cols - 4; ++x) {
            const float v = r[x];
            m[x] = static_cast<uint8_t>((v > minDet) & (v >= r[x - 1]) & (v >= r[x + 1]) & (v >= r0[x - 1]) & (v >= r0[x]) &
                                        (v >= r0[x + 1]) & (v >= r2[x - 1]) & (v >= r2[x]) & (v >= r2[x + 1]));
        }
        for (int x0 = 0; x0 < f.cols; x0 += 8) {
            uint64_t word = 0;
            std::memcpy(&word, m + x0, sizeof word);
            if (word == 0) continue;
            for (int x = x0; x < std::min(x0 + 8, f.cols - 4); ++x) {
                if (!m[x]) continue;
                const double var = variance(x, y);
                if (!(var > minVar)) continue;
                const auto response = static_cast<float>(r[x] / var);
                if (response > kSeed) seeds.push_back({response, x, y});
            }
        }
    }
    const size_t keep = static_cast<size_t>(std::max(64, perCorner * expected + 64));
    if (seeds.size() > keep) {
        std::nth_element(seeds.begin(), seeds.begin() + static_cast<ptrdiff_t>(keep), seeds.end(),
                         [](const Seed& a, const Seed& b) { return a.r > b.r; });
        seeds.resize(keep);
    }
    return seeds;
}

std::vector<Candidate> findCandidates(const cv::Mat& smooth, const cv::Mat& half, const std::vector<Seed>& seeds,
                                      const CheckerboardOptions& o, Screen level) {
    const int margin = std::clamp(o.maxRadius, 1, 15) + 1;

    // Screening at half resolution with half the radii at the seed itself:
    // the whole ring test (two rings of three pass; Screen::Strict) or any
    // one ring (Screen::Lenient). Most seeds in a textured background fail
    // here, at the cost of a few small rings instead of up to 16 full ring
    // tests. A seed that passed the strict (or coarse) screen needs one
    // full-resolution pixel to pass; the others two.
    CheckerboardOptions screen = o;
    screen.maxRadius = std::max(2, (std::clamp(o.maxRadius, 1, 15) + 1) / 2);
    screen.minRadius = std::clamp((o.minRadius + 1) / 2, 1, screen.maxRadius);
    std::vector<Candidate> raw;
    for (const Seed& s : seeds) {
        int hx = s.x, hy = s.y;  // half-resolution px
        if (level == Screen::Coarse) {
            // A quarter-resolution seed: the strict screen at the nearest
            // half-resolution pixels (behind one ring of the middle radius,
            // which rejects the background's seeds at less cost), the first
            // that passes is the seed. The middle ring passed, the strict
            // screen (two rings of three) needs one of the other two.
            static constexpr int kNear[9][2] = {{0, 0}, {1, 0}, {0, 1}, {-1, 0}, {0, -1}, {1, 1}, {-1, -1}, {1, -1}, {-1, 1}};
            const int rmid = (screen.minRadius + screen.maxRadius + 1) / 2;
            bool passed = false;
            for (int k = 0; k < 9 && !passed; ++k) {
                hx = 2 * s.x + kNear[k][0];
                hy = 2 * s.y + kNear[k][1];
                if (hx < screen.maxRadius || hy < screen.maxRadius || hx >= half.cols - screen.maxRadius ||
                    hy >= half.rows - screen.maxRadius)
                    continue;
                double mid = 0;
                passed = ringContrast(half, hx, hy, rmid, o.minContrast, mid) > 0 &&
                         (ringContrast(half, hx, hy, screen.minRadius, o.minContrast, mid) > 0 ||
                          ringContrast(half, hx, hy, screen.maxRadius, o.minContrast, mid) > 0);
            }
            if (!passed) continue;
        }
        if (level == Screen::Strict && !(ringTest(half, hx, hy, screen) > 0)) continue;
        if (level == Screen::Lenient && !ringScreen(half, hx, hy, screen)) continue;
        const int needed = level == Screen::Strict || level == Screen::Coarse ? 1 : 2;
        // Ring test on the full-resolution pixels around the seed: the
        // four nearest first (a seed none of them confirms is dropped: most
        // seeds in a textured background end there), then the ring of
        // twelve around them until two have passed.
        static constexpr int kOrder[16][2] = {{0, 0}, {1, 0}, {0, 1}, {1, 1}, {-1, 0}, {2, 0}, {-1, 1}, {2, 1},
                                              {0, -1}, {1, -1}, {0, 2}, {1, 2}, {-1, -1}, {2, -1}, {-1, 2}, {2, 2}};
        const int fx = 2 * hx, fy = 2 * hy;
        double sx = 0, sy = 0, sc = 0, sm = 0;
        int passed = 0;
        for (int k = 0; k < 16 && passed < needed; ++k) {
            if (passed == 0 && (k == 8 || (k == 4 && s.r < 5 * kSeed))) break;
            const int px = fx + kOrder[k][0], py = fy + kOrder[k][1];
            if (px < margin || py < margin || px >= smooth.cols - margin || py >= smooth.rows - margin) continue;
            double mid = 0;
            const double c = ringTest(smooth, px, py, o, &mid);
            if (c <= 0) continue;
            sx += px;
            sy += py;
            sc += c;
            sm += mid;
            ++passed;
        }
        if (passed >= needed) raw.push_back({cv::Point2d(sx / passed, sy / passed), sc / passed, sm / passed});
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
            merged.push_back({cv::Point2d(0, 0), 0, 0});
            count.push_back(0);
        }
        Candidate& m = merged[static_cast<size_t>(s)];
        m.p += raw[i].p * raw[i].contrast;
        m.contrast += raw[i].contrast;
        m.mid += raw[i].mid;
        ++count[static_cast<size_t>(s)];
    }
    for (size_t i = 0; i < merged.size(); ++i) {
        merged[i].p *= 1.0 / merged[i].contrast;
        merged[i].contrast /= count[i];
        merged[i].mid /= count[i];
    }
    return merged;
}

}  // namespace keystone::vision::surface::detail
