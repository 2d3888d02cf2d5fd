// The simulated checkerboard capture. The surface is fixed for a scene, so
// everything geometric is computed once, per camera pixel: the surface hit of
// the pixel's ray, and per projector where that hit falls in the projector
// image, how that position changes across the pixel (the Jacobian, from the
// neighbouring pixels, so the supersampled sub-rays need no intersection of
// their own), the defocus there and the radiometric factor (gain, hot spot,
// incidence, distance, shadowing). A render then decodes each projector
// image, blurs it to a few defocus levels, and per sub-ray blends the two
// levels around the pixel's defocus with bilinear samples.
#include "sim/checkerboard_capture.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "sim/random.hpp"

namespace keystone::sim {

namespace {

constexpr float kNoLight = -1e30f;

// Defocus levels: sigma_k = first * ratio^k, enough to cover [lo, hi].
constexpr double kLevelRatio = 1.3;

struct ProjectorPixel {
    float u = kNoLight, v = 0;    // projector px of the pixel centre's hit
    float ux = 0, vx = 0;         // d(u, v) / d camera x
    float uy = 0, vy = 0;         // d(u, v) / d camera y
    float level = 0;              // fractional index into the defocus levels
    float factor = 0;             // light at full white, linear, before albedo
};

}  // namespace

struct CheckerboardCapture::Cache {
    int width = 0, height = 0;
    std::vector<float> base;  // per pixel: albedo x vignetting x exposure (0: the ray misses)
    std::vector<float> room;  // per pixel: ambient + daylight, linear
    std::vector<std::vector<ProjectorPixel>> projectors;
    std::vector<std::vector<double>> levels;  // per projector: the defocus sigmas, projector px
    std::array<float, 256> decode{};
};

namespace {

Eigen::Matrix3d projectorK(cv::Size size, double throwRatio) {
    Eigen::Matrix3d K;
    const double f = throwRatio * size.width;
    K << f, 0, 0.5 * (size.width - 1), 0, f, 0.5 * (size.height - 1), 0, 0, 1;
    return K;
}

// Blur sigmas from the sharpest to the most defocused sigma in the scene.
std::vector<double> defocusLevels(double lo, double hi) {
    std::vector<double> levels{std::max(lo, 0.05)};
    while (levels.back() < hi) levels.push_back(levels.back() * kLevelRatio);
    return levels;
}

float levelIndex(const std::vector<double>& levels, double sigma) {
    if (sigma <= levels.front()) return 0;
    const double k = std::log(sigma / levels.front()) / std::log(kLevelRatio);
    return static_cast<float>(std::min(k, static_cast<double>(levels.size() - 1)));
}

}  // namespace

CaptureProjector aimedProjector(const CaptureScene& scene, cv::Size size, const Eigen::Vector3d& offset,
                                const Eigen::Vector3d& target, double throwRatio) {
    if (size.width <= 0 || size.height <= 0 || !(throwRatio > 0))
        throw std::invalid_argument("aimedProjector needs a positive size and throw ratio");
    const Eigen::Vector3d aim = scene.surfacePose.toCamera(target);
    const Eigen::Vector3d z = (aim - offset).normalized();
    const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
    const Eigen::Vector3d y = z.cross(x);
    CaptureProjector p;
    p.model.width = size.width;
    p.model.height = size.height;
    p.model.K = projectorK(size, throwRatio);
    p.R.row(0) = x.transpose();
    p.R.row(1) = y.transpose();
    p.R.row(2) = z.transpose();
    p.t = -p.R * offset;
    p.focusDistance = (aim - offset).norm();
    return p;
}

CaptureScene defaultCaptureScene(std::shared_ptr<const Surface> surface, cv::Size camera, bool distortion) {
    if (camera.width <= 0 || camera.height <= 0) throw std::invalid_argument("defaultCaptureScene needs a positive size");
    CaptureScene s;
    s.camera.width = camera.width;
    s.camera.height = camera.height;
    const double f = 0.95 * camera.width;
    s.camera.K << f, 0, 0.5 * (camera.width - 1) + 3.0, 0, f, 0.5 * (camera.height - 1) - 2.0, 0, 0, 1;
    if (distortion) s.camera.distortion = {-0.09, 0.03, 3e-4, -2e-4, 0.0};
    s.surface = std::move(surface);
    s.surfacePose.t = Eigen::Vector3d(0, 0, 2.0);
    s.projectors.push_back(aimedProjector(s, {1024, 768}, Eigen::Vector3d(0.02, -0.12, 0.05), Eigen::Vector3d::Zero()));
    return s;
}

CheckerboardCapture::CheckerboardCapture(CaptureScene scene) : scene_(std::move(scene)) {
    const CaptureScene& s = scene_;
    const vision::CameraModel& cam = s.camera;
    if (!s.surface) throw std::invalid_argument("CheckerboardCapture needs a surface");
    if (cam.width <= 0 || cam.height <= 0) throw std::invalid_argument("CheckerboardCapture needs a camera size");
    if (s.supersample < 1 || s.supersample > 8) throw std::invalid_argument("supersample must be 1..8");
    if (!(s.gamma > 0) || !(s.noiseSigma >= 0) || !(s.blurSigmaPx >= 0))
        throw std::invalid_argument("CaptureScene: gamma must be positive, blur and noise non-negative");
    for (const auto& p : s.projectors)
        if (p.model.width <= 0 || p.model.height <= 0 || !(p.focusDistance > 0) || !(p.defocusSigmaPx >= 0))
            throw std::invalid_argument("CaptureProjector needs a size, a positive focus distance and defocus >= 0");

    auto c = std::make_shared<Cache>();
    const int W = cam.width, H = cam.height;
    const size_t n = static_cast<size_t>(W) * static_cast<size_t>(H);
    c->width = W;
    c->height = H;
    c->base.assign(n, 0.0f);
    c->room.assign(n, 0.0f);
    for (int v = 0; v < 256; ++v) c->decode[static_cast<size_t>(v)] = static_cast<float>(std::pow(v / 255.0, s.gamma));

    // Surface hits of the pixel centres, camera frame; NaN for a miss.
    const Eigen::Matrix3d RwT = s.surfacePose.R.transpose();
    const Eigen::Vector3d originWall = s.surfacePose.toWall(Eigen::Vector3d::Zero());
    std::vector<Eigen::Vector3d> hits(n, Eigen::Vector3d::Constant(std::nan("")));
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const Eigen::Vector3d dir = cam.ray(Eigen::Vector2d(x, y));
            if (const auto Xw = s.surface->intersect(originWall, RwT * dir)) {
                const Eigen::Vector3d X = s.surfacePose.toCamera(*Xw);
                if (X.z() > 0) hits[static_cast<size_t>(y) * W + x] = X;
            }
        }
    const auto valid = [&](int x, int y) {
        return x >= 0 && y >= 0 && x < W && y < H && !std::isnan(hits[static_cast<size_t>(y) * W + x].x());
    };
    const auto hit = [&](int x, int y) -> const Eigen::Vector3d& { return hits[static_cast<size_t>(y) * W + x]; };
    // Difference of a per-pixel quantity along x or y, central where both
    // neighbours are on the surface, one-sided otherwise.
    const auto derivative = [&](int x, int y, int dx, int dy, auto&& value) -> Eigen::Vector3d {
        const bool plus = valid(x + dx, y + dy), minus = valid(x - dx, y - dy);
        if (plus && minus) return 0.5 * (value(x + dx, y + dy) - value(x - dx, y - dy));
        if (plus) return value(x + dx, y + dy) - value(x, y);
        if (minus) return value(x, y) - value(x - dx, y - dy);
        return Eigen::Vector3d::Zero();
    };

    // Room light and the camera's own gain.
    const double cx = 0.5 * (W - 1), cy = 0.5 * (H - 1);
    const double r2corner = cx * cx + cy * cy;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            if (!valid(x, y)) continue;
            const size_t i = static_cast<size_t>(y) * W + x;
            const double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / r2corner;
            c->base[i] = static_cast<float>(s.albedo * s.exposure * std::max(0.0, 1.0 - s.vignetting * r2));
            const double fade = std::max(0.0, 1.0 - x / (s.daylightFalloff * W));
            c->room[i] = static_cast<float>(s.ambient + s.daylight * fade * fade);
        }

    for (const CaptureProjector& p : s.projectors) {
        std::vector<ProjectorPixel> px(n);
        const Eigen::Vector3d Cp = -p.R.transpose() * p.t;
        const double pcx = 0.5 * (p.model.width - 1), pcy = 0.5 * (p.model.height - 1);
        const double pr2corner = pcx * pcx + pcy * pcy;
        // Projector pixel of each hit, for the Jacobian.
        std::vector<Eigen::Vector3d> uv(n, Eigen::Vector3d::Zero());
        for (size_t i = 0; i < n; ++i) {
            if (std::isnan(hits[i].x())) continue;
            const Eigen::Vector3d h = p.model.K * (p.R * hits[i] + p.t);
            if (h.z() > 0) uv[i] = Eigen::Vector3d(h.x() / h.z(), h.y() / h.z(), 0);
        }
        double sigmaLo = 1e9, sigmaHi = 0;
        std::vector<double> sigmas(n, 0.0);
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                if (!valid(x, y)) continue;
                const size_t i = static_cast<size_t>(y) * W + x;
                const Eigen::Vector3d& X = hit(x, y);
                const Eigen::Vector3d Xp = p.R * X + p.t;
                if (!(Xp.z() > 0)) continue;
                const double u = uv[i].x(), v = uv[i].y();
                if (u < -4 || v < -4 || u > p.model.width + 3 || v > p.model.height + 3) continue;
                // Shadowed when the projector's ray towards X meets the surface first.
                const Eigen::Vector3d toX = X - Cp;
                const double dist = toX.norm();
                const auto first = s.surface->intersect(s.surfacePose.toWall(Cp), RwT * (toX / dist));
                if (!first || (s.surfacePose.toCamera(*first) - Cp).norm() < dist - 1e-4) continue;
                // Surface normal from the neighbouring hits; cosine of incidence.
                const auto at = [&](int xx, int yy) { return hit(xx, yy); };
                const Eigen::Vector3d nx = derivative(x, y, 1, 0, at), ny = derivative(x, y, 0, 1, at);
                Eigen::Vector3d normal = nx.cross(ny);
                double cosine = 1;
                if (normal.norm() > 0) cosine = std::abs(normal.normalized().dot(toX / dist));
                const double r2 = ((u - pcx) * (u - pcx) + (v - pcy) * (v - pcy)) / pr2corner;
                const double falloff = std::max(0.0, 1.0 - p.hotSpot * r2);
                const double distance = (p.focusDistance * p.focusDistance) / (dist * dist);
                ProjectorPixel& q = px[i];
                q.u = static_cast<float>(u);
                q.v = static_cast<float>(v);
                const auto at2 = [&](int xx, int yy) { return uv[static_cast<size_t>(yy) * W + xx]; };
                const Eigen::Vector3d dx = derivative(x, y, 1, 0, at2), dy = derivative(x, y, 0, 1, at2);
                q.ux = static_cast<float>(dx.x());
                q.vx = static_cast<float>(dx.y());
                q.uy = static_cast<float>(dy.x());
                q.vy = static_cast<float>(dy.y());
                q.factor = static_cast<float>(p.gain * falloff * cosine * distance);
                const double sigma = p.defocusSigmaPx + p.defocusPerDioptre * std::abs(1.0 / Xp.z() - 1.0 / p.focusDistance);
                sigmas[i] = sigma;
                sigmaLo = std::min(sigmaLo, sigma);
                sigmaHi = std::max(sigmaHi, sigma);
            }
        if (sigmaHi < sigmaLo) sigmaLo = sigmaHi = p.defocusSigmaPx;
        c->levels.push_back(defocusLevels(sigmaLo, sigmaHi));
        for (size_t i = 0; i < n; ++i)
            if (px[i].u != kNoLight) px[i].level = levelIndex(c->levels.back(), sigmas[i]);
        c->projectors.push_back(std::move(px));
    }
    cache_ = std::move(c);
}

cv::Mat CheckerboardCapture::render(const std::vector<cv::Mat>& projectorImages, uint64_t seed) const {
    const CaptureScene& s = scene_;
    const Cache& c = *cache_;
    if (projectorImages.size() != s.projectors.size())
        throw std::invalid_argument("CheckerboardCapture::render needs one image per projector");
    const int W = c.width, H = c.height;
    cv::Mat linear(H, W, CV_32FC3);
    for (int y = 0; y < H; ++y) {
        float* out = linear.ptr<float>(y);
        for (int x = 0; x < W; ++x) {
            const float room = c.room[static_cast<size_t>(y) * W + x];
            out[3 * x] = out[3 * x + 1] = out[3 * x + 2] = room;
        }
    }

    const int ss = s.supersample;
    const float weight = 1.0f / static_cast<float>(ss * ss);
    for (size_t k = 0; k < s.projectors.size(); ++k) {
        const cv::Mat& img = projectorImages[k];
        if (img.empty()) continue;
        const CaptureProjector& p = s.projectors[k];
        if (img.type() != CV_8UC3 || img.cols != p.model.width || img.rows != p.model.height)
            throw std::invalid_argument("CheckerboardCapture::render: a projector image is not 8-bit BGR of its projector's size");
        const std::vector<double>& levels = c.levels[k];
        const int pad = static_cast<int>(std::ceil(4 * levels.back())) + 2;
        cv::Mat decoded(img.rows + 2 * pad, img.cols + 2 * pad, CV_32FC3, cv::Scalar::all(0));
        for (int y = 0; y < img.rows; ++y) {
            const uchar* src = img.ptr<uchar>(y);
            float* dst = decoded.ptr<float>(y + pad) + 3 * pad;
            for (int i = 0; i < 3 * img.cols; ++i) dst[i] = c.decode[src[i]];
        }
        std::vector<cv::Mat> stack(levels.size());
        for (size_t l = 0; l < levels.size(); ++l)
            cv::GaussianBlur(decoded, stack[l], cv::Size(), levels[l], levels[l], cv::BORDER_CONSTANT);
        const int cols = decoded.cols, rows = decoded.rows;
        const auto sample = [&](const cv::Mat& m, double u, double v, float* acc, float w) {
            u += pad;
            v += pad;
            if (!(u >= 0 && v >= 0 && u < cols - 1 && v < rows - 1)) return;
            const int i0 = static_cast<int>(u), j0 = static_cast<int>(v);
            const auto fu = static_cast<float>(u - i0), fv = static_cast<float>(v - j0);
            const float* p0 = m.ptr<float>(j0) + 3 * i0;
            const float* p1 = m.ptr<float>(j0 + 1) + 3 * i0;
            for (int ch = 0; ch < 3; ++ch)
                acc[ch] += w * ((1 - fv) * ((1 - fu) * p0[ch] + fu * p0[3 + ch]) + fv * ((1 - fu) * p1[ch] + fu * p1[3 + ch]));
        };
        const std::vector<ProjectorPixel>& px = c.projectors[k];
        for (int y = 0; y < H; ++y) {
            float* out = linear.ptr<float>(y);
            for (int x = 0; x < W; ++x) {
                const ProjectorPixel& q = px[static_cast<size_t>(y) * W + x];
                if (q.u == kNoLight) continue;
                const int l0 = static_cast<int>(q.level);
                const int l1 = std::min(l0 + 1, static_cast<int>(levels.size()) - 1);
                const float f = q.level - static_cast<float>(l0);
                float acc[3] = {0, 0, 0};
                for (int j = 0; j < ss; ++j)
                    for (int i = 0; i < ss; ++i) {
                        const double ox = (i + 0.5) / ss - 0.5, oy = (j + 0.5) / ss - 0.5;
                        const double u = q.u + q.ux * ox + q.uy * oy, v = q.v + q.vx * ox + q.vy * oy;
                        sample(stack[static_cast<size_t>(l0)], u, v, acc, (1 - f) * weight);
                        if (f > 0) sample(stack[static_cast<size_t>(l1)], u, v, acc, f * weight);
                    }
                for (int ch = 0; ch < 3; ++ch) out[3 * x + ch] += q.factor * acc[ch];
            }
        }
    }
    for (int y = 0; y < H; ++y) {
        float* out = linear.ptr<float>(y);
        for (int x = 0; x < W; ++x) {
            const float b = c.base[static_cast<size_t>(y) * W + x];
            for (int ch = 0; ch < 3; ++ch) out[3 * x + ch] *= b;
        }
    }
    if (s.blurSigmaPx > 0) cv::GaussianBlur(linear, linear, cv::Size(), s.blurSigmaPx, s.blurSigmaPx, cv::BORDER_REPLICATE);

    cv::Mat frame(H, W, CV_8UC3);
    detail::GaussianNoise noise(seed);
    const auto encode = static_cast<float>(1.0 / s.gamma);
    const auto sigma = static_cast<float>(s.noiseSigma);
    for (int y = 0; y < H; ++y) {
        const float* src = linear.ptr<float>(y);
        uchar* dst = frame.ptr<uchar>(y);
        for (int i = 0; i < 3 * W; ++i) {
            float v = 255.0f * std::pow(std::max(src[i], 0.0f), encode);
            if (sigma > 0) v += sigma * noise.next();
            dst[i] = cv::saturate_cast<uchar>(v);
        }
    }
    return frame;
}

std::optional<Eigen::Vector2d> CheckerboardCapture::projectorToCamera(size_t index, const Eigen::Vector2d& xp) const {
    const CaptureScene& s = scene_;
    if (index >= s.projectors.size()) throw std::out_of_range("CheckerboardCapture: no such projector");
    const CaptureProjector& p = s.projectors[index];
    const Eigen::Vector3d Cp = -p.R.transpose() * p.t;
    const Eigen::Vector3d dir = p.R.transpose() * (p.model.K.inverse() * xp.homogeneous());
    const Eigen::Matrix3d RwT = s.surfacePose.R.transpose();
    const auto Xw = s.surface->intersect(s.surfacePose.toWall(Cp), (RwT * dir).normalized());
    if (!Xw) return std::nullopt;
    const Eigen::Vector3d X = s.surfacePose.toCamera(*Xw);
    if (!(X.z() > 0)) return std::nullopt;
    // Hidden from the camera when its own ray meets the surface first.
    const auto seen = s.surface->intersect(s.surfacePose.toWall(Eigen::Vector3d::Zero()), RwT * X.normalized());
    if (!seen || (s.surfacePose.toCamera(*seen) - X).norm() > 1e-6) return std::nullopt;
    const Eigen::Vector2d px = s.camera.project(X);
    if (px.x() < -0.5 || px.y() < -0.5 || px.x() > s.camera.width - 0.5 || px.y() > s.camera.height - 0.5)
        return std::nullopt;
    return px;
}

std::vector<std::optional<cv::Point2d>> CheckerboardCapture::projectorToCamera(size_t index,
                                                                                const std::vector<cv::Point2d>& xp) const {
    std::vector<std::optional<cv::Point2d>> out;
    out.reserve(xp.size());
    for (const auto& q : xp) {
        const auto c = projectorToCamera(index, Eigen::Vector2d(q.x, q.y));
        out.push_back(c ? std::optional<cv::Point2d>(cv::Point2d(c->x(), c->y())) : std::nullopt);
    }
    return out;
}

}  // namespace keystone::sim
