// The sensor and ISP model (camera_effects.hpp). Noise comes from seeded
// streams in a fixed order, so a frame is a pure function of its inputs.
#include "sim/camera_effects.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <vector>

#include "sim/random.hpp"

namespace keystone::sim {

namespace {

constexpr double kTwoPi = 2 * std::numbers::pi;

float srgbEncode(float v) {
    return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

// Exposure gain and (B, G, R) white-balance gains for this frame.
struct Gains {
    double exposure = 1;
    cv::Vec3d balance{1, 1, 1};
};

Gains gainsFor(const cv::Mat& linear, const SensorModel& s, const DevelopInput& in) {
    Gains g;
    g.exposure = s.exposureGain;
    detail::Random phases(in.sensorSeed ^ 0xae5eedULL);
    const double p1 = phases.uniform(0, kTwoPi), p2 = phases.uniform(0, kTwoPi), p3 = phases.uniform(0, kTwoPi),
                 p4 = phases.uniform(0, kTwoPi);
    const double t = in.time;
    cv::Scalar mean;
    if (s.exposure == AutoControl::Chase || s.whiteBalance == AutoControl::Chase) mean = cv::mean(linear);
    if (s.exposure == AutoControl::Drift) {
        g.exposure *= 1 + s.exposureDrift * (0.6 * std::sin(kTwoPi * t / 6.1 + p1) + 0.4 * std::sin(kTwoPi * t / 2.3 + p2));
    } else if (s.exposure == AutoControl::Chase) {
        // The meter reads the luminance-weighted mean; the controller closes
        // 85% of the gap in log exposure (a real one takes a few frames; this
        // one answers within the frame, which is the harder case to track).
        const double meter = std::max(1e-4, 0.25 * mean[0] + 0.5 * mean[1] + 0.25 * mean[2]);
        g.exposure = std::clamp(std::pow(s.exposureTarget / (g.exposure * meter), 0.85), 0.2, 8.0) * g.exposure;
    }
    if (s.whiteBalance == AutoControl::Drift) {
        g.balance[0] = 1 + s.whiteBalanceDrift * std::sin(kTwoPi * t / 4.1 + p3);
        g.balance[2] = 1 + s.whiteBalanceDrift * std::sin(kTwoPi * t / 5.3 + p4);
    } else if (s.whiteBalance == AutoControl::Chase) {
        // Grey world: R and B gains that make the frame's means equal to
        // green's. A frame full of projected green pulls the balance magenta.
        for (const int c : {0, 2})
            g.balance[c] = std::clamp(std::pow(std::max(mean[1], 1e-4) / std::max(mean[c], 1e-4), 0.8), 0.5, 2.0);
    }
    return g;
}

// Photon and read noise on a linear value, saturating at full well.
inline float sensorSample(float x, double fullWell, double readNoise, detail::GaussianNoise& noise) {
    if (fullWell > 0) {
        const double electrons = std::max(0.0, static_cast<double>(x)) * fullWell;
        const double sigma = std::sqrt(electrons + readNoise * readNoise);
        x = static_cast<float>((electrons + sigma * noise.next()) / fullWell);
    }
    return std::clamp(x, 0.0f, 1.0f);
}

}  // namespace

float toneEncode(ToneCurve curve, double gamma, float v) {
    v = std::clamp(v, 0.0f, 1.0f);
    switch (curve) {
        case ToneCurve::Gamma: return std::pow(v, static_cast<float>(1.0 / gamma));
        case ToneCurve::Srgb: return srgbEncode(v);
        case ToneCurve::Filmic: {
            // sRGB, then an S-curve around mid-grey pulled 35% of the way to
            // smoothstep: deeper shadows, brighter midtones, a soft shoulder.
            const float s = srgbEncode(v);
            return s + 0.35f * (s * s * (3 - 2 * s) - s);
        }
    }
    return v;
}

cv::Mat developFrame(const cv::Mat& linear, const SensorModel& s, const DevelopInput& in) {
    if (linear.type() != CV_32FC3) throw std::invalid_argument("developFrame needs CV_32FC3 linear light");
    const int W = linear.cols, H = linear.rows;
    cv::Mat frame(H, W, CV_8UC3);
    detail::GaussianNoise noise(in.frameSeed);
    const double sigma = in.noiseSigma;

    if (!s.active()) {
        // The plain camera: gamma, then Gaussian noise in grey levels.
        const auto encode = static_cast<float>(1.0 / in.gamma);
        for (int y = 0; y < H; ++y) {
            const float* src = linear.ptr<float>(y);
            uchar* dst = frame.ptr<uchar>(y);
            for (int i = 0; i < 3 * W; ++i) {
                float v = 255.0f * std::pow(std::max(src[i], 0.0f), encode);
                if (sigma > 0) v += static_cast<float>(sigma * noise.next());
                dst[i] = cv::saturate_cast<uchar>(v);
            }
        }
        return frame;
    }

    const Gains gains = gainsFor(linear, s, in);
    cv::Vec3f scale;
    for (int c = 0; c < 3; ++c) scale[c] = static_cast<float>(gains.exposure * gains.balance[c]);
    const double cx = 0.5 * (W - 1), cy = 0.5 * (H - 1);
    const double r2corner = (cx + 0.5) * (cx + 0.5) + (cy + 0.5) * (cy + 0.5);
    const auto vig = static_cast<float>(s.lensVignetting);
    const float black = static_cast<float>(s.blackLevel);

    // Linear light as the sensor records it, after gains and vignetting:
    // per channel, or one channel per pixel under the colour filter array.
    cv::Mat sensed(H, W, s.bayer ? CV_32F : CV_32FC3);
    for (int y = 0; y < H; ++y) {
        const float* src = linear.ptr<float>(y);
        float* dst = sensed.ptr<float>(y);
        const double dy = y - cy;
        for (int x = 0; x < W; ++x) {
            const double dx = x - cx;
            const float fall = vig > 0 ? 1.0f - vig * static_cast<float>((dx * dx + dy * dy) / r2corner) : 1.0f;
            if (s.bayer) {
                // RGGB: red at (even, even), blue at (odd, odd), green elsewhere.
                const int c = (y % 2 == 0) ? (x % 2 == 0 ? 2 : 1) : (x % 2 == 0 ? 1 : 0);
                dst[x] = sensorSample(src[3 * x + c] * scale[c] * fall, s.fullWellElectrons, s.readNoiseElectrons, noise) + black;
            } else {
                for (int c = 0; c < 3; ++c)
                    dst[3 * x + c] =
                        sensorSample(src[3 * x + c] * scale[c] * fall, s.fullWellElectrons, s.readNoiseElectrons, noise) +
                        black;
            }
        }
    }
    if (s.hotPixelFraction > 0) {
        // Fixed pixels (the camera's, not the frame's), each with its own
        // dark current; the demosaic smears them into small coloured spots.
        detail::Random hot(in.sensorSeed ^ 0x407b1e5ULL);
        const auto count = static_cast<long>(s.hotPixelFraction * W * H);
        for (long k = 0; k < count; ++k) {
            const int x = std::min(W - 1, static_cast<int>(hot.uniform() * W));
            const int y = std::min(H - 1, static_cast<int>(hot.uniform() * H));
            const auto level = static_cast<float>(hot.uniform(0.3, 1.0));
            float* p = sensed.ptr<float>(y) + (s.bayer ? x : 3 * x);
            for (int c = 0; c < (s.bayer ? 1 : 3); ++c) p[c] = std::max(p[c], level);
        }
    }
    cv::Mat rgb;
    if (s.bayer) {
        cv::Mat raw16;
        sensed.convertTo(raw16, CV_16U, 65535.0);
        cv::Mat demosaiced;
        // OpenCV names a Bayer pattern by the second row's second and third
        // pixels: an RGGB sensor is its "BG" pattern.
        cv::demosaicing(raw16, demosaiced, cv::COLOR_BayerBG2BGR);
        demosaiced.convertTo(rgb, CV_32FC3, 1.0 / 65535.0);
    } else {
        rgb = sensed;
    }

    // Tone curve through a table over the (clipped) linear range.
    constexpr int kLut = 4096;
    std::vector<float> lut(kLut + 1);
    for (int i = 0; i <= kLut; ++i) lut[static_cast<size_t>(i)] = 255.0f * toneEncode(s.tone, in.gamma, static_cast<float>(i) / kLut);
    for (int y = 0; y < H; ++y) {
        const float* src = rgb.ptr<float>(y);
        uchar* dst = frame.ptr<uchar>(y);
        for (int i = 0; i < 3 * W; ++i) {
            const float u = std::clamp(src[i], 0.0f, 1.0f) * kLut;
            const int k = std::min(kLut - 1, static_cast<int>(u));
            float v = lut[static_cast<size_t>(k)] + (u - static_cast<float>(k)) * (lut[static_cast<size_t>(k) + 1] - lut[static_cast<size_t>(k)]);
            if (sigma > 0) v += static_cast<float>(sigma * noise.next());
            dst[i] = cv::saturate_cast<uchar>(v);
        }
    }
    if (s.chroma != ChromaFormat::Full) frame = subsampleChroma(frame, s.chroma);
    if (s.jpegQuality > 0) frame = jpegRoundTrip(frame, s.jpegQuality);
    return frame;
}

cv::Mat subsampleChroma(const cv::Mat& bgr, ChromaFormat format) {
    if (format == ChromaFormat::Full) return bgr.clone();
    if (bgr.type() != CV_8UC3 || bgr.cols % 2 || bgr.rows % 2)
        throw std::invalid_argument("subsampleChroma needs 8-bit BGR of even width and height");
    const int W = bgr.cols, H = bgr.rows;
    // BT.601 video range, the encoding OpenCV's YUV decoders expect.
    cv::Mat Y(H, W, CV_32F), U(H, W, CV_32F), V(H, W, CV_32F);
    for (int y = 0; y < H; ++y) {
        const uchar* p = bgr.ptr<uchar>(y);
        for (int x = 0; x < W; ++x) {
            const float b = p[3 * x], g = p[3 * x + 1], r = p[3 * x + 2];
            Y.at<float>(y, x) = 16 + 0.257f * r + 0.504f * g + 0.098f * b;
            U.at<float>(y, x) = 128 - 0.148f * r - 0.291f * g + 0.439f * b;
            V.at<float>(y, x) = 128 + 0.439f * r - 0.368f * g - 0.071f * b;
        }
    }
    const auto q = [](float v) { return cv::saturate_cast<uchar>(v); };
    cv::Mat out;
    if (format == ChromaFormat::Yuyv422) {
        cv::Mat yuyv(H, W, CV_8UC2);
        for (int y = 0; y < H; ++y) {
            uchar* d = yuyv.ptr<uchar>(y);
            for (int x = 0; x < W; x += 2) {
                d[2 * x] = q(Y.at<float>(y, x));
                d[2 * x + 1] = q(0.5f * (U.at<float>(y, x) + U.at<float>(y, x + 1)));
                d[2 * x + 2] = q(Y.at<float>(y, x + 1));
                d[2 * x + 3] = q(0.5f * (V.at<float>(y, x) + V.at<float>(y, x + 1)));
            }
        }
        cv::cvtColor(yuyv, out, cv::COLOR_YUV2BGR_YUYV);
    } else {
        cv::Mat nv12(H * 3 / 2, W, CV_8U);
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) nv12.at<uchar>(y, x) = q(Y.at<float>(y, x));
        for (int y = 0; y < H; y += 2) {
            uchar* d = nv12.ptr<uchar>(H + y / 2);
            for (int x = 0; x < W; x += 2) {
                d[x] = q(0.25f * (U.at<float>(y, x) + U.at<float>(y, x + 1) + U.at<float>(y + 1, x) + U.at<float>(y + 1, x + 1)));
                d[x + 1] = q(0.25f * (V.at<float>(y, x) + V.at<float>(y, x + 1) + V.at<float>(y + 1, x) + V.at<float>(y + 1, x + 1)));
            }
        }
        cv::cvtColor(nv12, out, cv::COLOR_YUV2BGR_NV12);
    }
    return out;
}

cv::Mat jpegRoundTrip(const cv::Mat& bgr, int quality) {
    if (quality < 1 || quality > 100) throw std::invalid_argument("JPEG quality must be 1..100");
    std::vector<uchar> buffer;
    if (!cv::imencode(".jpg", bgr, buffer, {cv::IMWRITE_JPEG_QUALITY, quality}))
        throw std::runtime_error("JPEG encoding failed");
    cv::Mat out = cv::imdecode(buffer, cv::IMREAD_COLOR);
    if (out.empty()) throw std::runtime_error("JPEG decoding failed");
    return out;
}

double blockiness(const cv::Mat& bgr) {
    cv::Mat grey;
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    grey.convertTo(grey, CV_32F);
    double boundary = 0, inner = 0;
    long nb = 0, ni = 0;
    for (int y = 0; y + 1 < grey.rows; ++y) {
        for (int x = 0; x + 1 < grey.cols; ++x) {
            const float v = grey.at<float>(y, x);
            const double dx = std::abs(grey.at<float>(y, x + 1) - v), dy = std::abs(grey.at<float>(y + 1, x) - v);
            if ((x + 1) % 8 == 0) boundary += dx, ++nb;
            else inner += dx, ++ni;
            if ((y + 1) % 8 == 0) boundary += dy, ++nb;
            else inner += dy, ++ni;
        }
    }
    return nb && ni && inner > 0 ? (boundary / static_cast<double>(nb)) / (inner / static_cast<double>(ni)) : 1.0;
}

}  // namespace keystone::sim
