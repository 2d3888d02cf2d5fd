// Sub-pixel refinement of the checkerboard corners: the shading envelope and
// the gradient-orthogonality fit on a small normalised patch per corner.
//
// The surface's shading (incidence, vignetting, a hot spot, daylight) varies
// slowly against the squares. The local bright and dark envelopes over about
// one square remove it, so it does not pull the corners; being smooth they
// are computed at a quarter (or half) of the resolution, and each corner's
// patch interpolates them bilinearly between the patch's corners. Only the
// pixels of the patches are normalised and differentiated, never the whole
// board.
#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "vision/surface/checkerboard_detail.hpp"

namespace keystone::vision::surface::detail {

Workspace& threadWorkspace() {
    thread_local Workspace ws;
    return ws;
}

Envelope shadingEnvelope(const cv::Mat& half, const cv::Mat& quarter, double spacing, const cv::Rect2d& region,
                         Workspace& ws) {
    const cv::Mat* src = &half;
    double scale = 2;
    if (spacing >= 24) {
        src = &quarter;
        scale = 4;
    }
    const int k = std::max(3, static_cast<int>(std::lround(spacing / scale)) | 1);
    // Only over the region (and the filters' reach beyond it, so that its
    // border is as if the whole image had been filtered).
    const double reach = 2 * k + 2;
    const cv::Rect roi = cv::Rect(cv::Point(static_cast<int>(std::floor(region.x / scale - reach)),
                                            static_cast<int>(std::floor(region.y / scale - reach))),
                                  cv::Point(static_cast<int>(std::ceil(region.br().x / scale + reach)),
                                            static_cast<int>(std::ceil(region.br().y / scale + reach)))) &
                         cv::Rect(0, 0, src->cols, src->rows);
    const cv::Mat part = (*src)(roi.empty() ? cv::Rect(0, 0, src->cols, src->rows) : roi);
    const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, {k, k});
    cv::dilate(part, ws.hi8, kernel);
    cv::erode(part, ws.lo8, kernel);
    // The box means straight from the 8-bit envelopes into floats.
    cv::boxFilter(ws.hi8, ws.hi, CV_32F, {k, k});
    cv::boxFilter(ws.lo8, ws.lo, CV_32F, {k, k});
    // pyrDown's pixel i covers full-resolution pixels scale*i .. scale*i + scale - 1.
    return Envelope{&ws.lo, &ws.hi, scale, 0.5 * (scale - 1), roi.empty() ? cv::Point(0, 0) : roi.tl()};
}

namespace {

float bilinear(const cv::Mat& m, double x, double y) {
    x = std::clamp(x, 0.0, m.cols - 1.001);
    y = std::clamp(y, 0.0, m.rows - 1.001);
    const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
    const auto fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
    const float* r0 = m.ptr<float>(y0);
    const float* r1 = m.ptr<float>(y0 + 1);
    return (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) + fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
}

// The normalised patch around (cx, cy), half-size `size`, and its Sobel
// gradients (valid one pixel inside the patch): scratch holds the patch,
// then gx, then gy, each n x n.
struct Patch {
    int cx = 0, cy = 0, size = 0, n = 0;
    const float* gx = nullptr;
    const float* gy = nullptr;
};

bool makePatch(const cv::Mat& smooth, const Envelope& env, int cx, int cy, int size, std::vector<float>& scratch, Patch& out) {
    if (cx - size < 0 || cy - size < 0 || cx + size >= smooth.cols || cy + size >= smooth.rows) return false;
    const int n = 2 * size + 1;
    scratch.resize(static_cast<size_t>(3 * n * n));
    float* norm = scratch.data();
    float* gx = norm + n * n;
    float* gy = gx + n * n;
    // The envelopes at the patch's four corners, bilinear in between.
    float lo[2][2], hi[2][2];
    for (int b = 0; b < 2; ++b)
        for (int a = 0; a < 2; ++a) {
            const double x = (cx + (a ? size : -size) - env.offset) / env.scale - env.origin.x;
            const double y = (cy + (b ? size : -size) - env.offset) / env.scale - env.origin.y;
            lo[b][a] = bilinear(*env.lo, x, y);
            hi[b][a] = bilinear(*env.hi, x, y);
        }
    const float inv = 1.0f / static_cast<float>(n - 1);
    for (int v = 0; v < n; ++v) {
        const float t = static_cast<float>(v) * inv;
        const float lo0 = lo[0][0] + t * (lo[1][0] - lo[0][0]), lo1 = lo[0][1] + t * (lo[1][1] - lo[0][1]);
        const float hi0 = hi[0][0] + t * (hi[1][0] - hi[0][0]), hi1 = hi[0][1] + t * (hi[1][1] - hi[0][1]);
        const uchar* __restrict row = smooth.ptr<uchar>(cy - size + v) + (cx - size);
        float* __restrict dst = norm + v * n;
        for (int u = 0; u < n; ++u) {
            const float s = static_cast<float>(u) * inv;
            const float l = lo0 + s * (lo1 - lo0), h = hi0 + s * (hi1 - hi0);
            const float range = h - l > 1.0f ? h - l : 1.0f;  // a select, so that the loop vectorises
            dst[u] = 255.0f * (static_cast<float>(row[u]) - l) / range;
        }
    }
    for (int v = 1; v < n - 1; ++v) {
        const float* r0 = norm + (v - 1) * n;
        const float* r1 = r0 + n;
        const float* r2 = r1 + n;
        for (int u = 1; u < n - 1; ++u) {
            gx[v * n + u] = (r0[u + 1] - r0[u - 1]) + 2 * (r1[u + 1] - r1[u - 1]) + (r2[u + 1] - r2[u - 1]);
            gy[v * n + u] = (r2[u - 1] + 2 * r2[u] + r2[u + 1]) - (r0[u - 1] + 2 * r0[u] + r0[u + 1]);
        }
    }
    out = Patch{cx, cy, size, n, gx, gy};
    return true;
}

}  // namespace

bool refineCorner(const cv::Mat& smooth, const Envelope& env, int half, cv::Point2d& p, std::vector<float>& scratch) {
    if (half < 1 || half > 31) return false;
    const cv::Point2d start = p;
    const double sigma2 = 2.0 * (0.6 * half) * (0.6 * half);
    // The patch: the window, the Sobel's border and 2 px for the corner to move.
    const int size = half + 3;
    Patch patch;
    for (int it = 0; it < 12; ++it) {
        const int cx = static_cast<int>(std::lround(p.x)), cy = static_cast<int>(std::lround(p.y));
        if (patch.n == 0 || std::abs(cx - patch.cx) > 2 || std::abs(cy - patch.cy) > 2)
            if (!makePatch(smooth, env, cx, cy, size, scratch, patch)) return false;
        // The Gaussian weight is separable, and along a row or column the
        // ratio of neighbouring weights is itself geometric: three
        // exponentials per axis instead of one per pixel.
        std::array<float, 64> wx, wy;  // NOLINT: written before read
        const double step2 = std::exp(-2.0 / sigma2);
        const auto gaussianRow = [&](double offset, std::array<float, 64>& w) {
            // w(k) = exp(-(k - offset)^2 / sigma2) for k = -half .. half.
            const double d0 = -half - offset;
            double value = std::exp(-d0 * d0 / sigma2), ratio = std::exp(-(2 * d0 + 1) / sigma2);
            for (int k = 0; k <= 2 * half; ++k) {
                w[static_cast<size_t>(k)] = static_cast<float>(value);
                value *= ratio;
                ratio *= step2;
            }
        };
        gaussianRow(p.x - cx, wx);
        gaussianRow(p.y - cy, wy);
        // Sums in coordinates relative to the window's centre (cx, cy),
        // accumulated per column over the rows (element-wise, so the loop
        // vectorises), then over the columns.
        // (Only the window's n columns are cleared: this runs a few times
        // per corner.)
        std::array<float, 64> su, sb, sg, sbk, sgk;  // NOLINT: uu, ug, gg, ug * k, gg * k per column
        const int n = 2 * half + 1;
        std::fill_n(su.begin(), n, 0.0f);
        std::fill_n(sb.begin(), n, 0.0f);
        std::fill_n(sg.begin(), n, 0.0f);
        std::fill_n(sbk.begin(), n, 0.0f);
        std::fill_n(sgk.begin(), n, 0.0f);
        for (int k = -half; k <= half; ++k) {
            const int v = cy + k - patch.cy + patch.size;
            const float* __restrict rx = patch.gx + v * patch.n + (cx - patch.cx + patch.size) - half;
            const float* __restrict ry = patch.gy + v * patch.n + (cx - patch.cx + patch.size) - half;
            const float wRow = wy[static_cast<size_t>(k + half)], fk = static_cast<float>(k);
            for (int l = 0; l < n; ++l) {
                const float w = wRow * wx[static_cast<size_t>(l)];
                const float u = rx[l], g = ry[l];
                const float ug = w * u * g, gg = w * g * g;
                su[static_cast<size_t>(l)] += w * u * u;
                sb[static_cast<size_t>(l)] += ug;
                sg[static_cast<size_t>(l)] += gg;
                sbk[static_cast<size_t>(l)] += ug * fk;
                sgk[static_cast<size_t>(l)] += gg * fk;
            }
        }
        double a = 0, b = 0, c = 0, bx = 0, by = 0;
        for (int l = 0; l < n; ++l) {
            const double fl = l - half;
            const auto i = static_cast<size_t>(l);
            a += su[i];
            b += sb[i];
            c += sg[i];
            bx += su[i] * fl + sbk[i];
            by += sb[i] * fl + sgk[i];
        }
        const double det = a * c - b * b;
        if (!(det > 1e-9 * (a + c) * (a + c))) return false;
        const cv::Point2d next(cx + (c * bx - b * by) / det, cy + (a * by - b * bx) / det);
        const double step = std::hypot(next.x - p.x, next.y - p.y);
        p = next;
        if (std::hypot(p.x - start.x, p.y - start.y) > half) return false;
        if (step < 0.01) break;
    }
    return true;
}

}  // namespace keystone::vision::surface::detail
