// The sensor and ISP effects (sim/camera_effects.hpp), each shown present on
// small synthetic linear images: what the effect does to the frame is
// measured against what its parameter says.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "sim/camera_effects.hpp"

namespace keystone::sim {
namespace {

cv::Mat flat(float level, int w = 64, int h = 48) { return cv::Mat(h, w, CV_32FC3, cv::Scalar::all(level)); }

DevelopInput linearInput(double time = 0) {
    DevelopInput in;
    in.gamma = 1.0;  // identity tone curve: 8-bit values proportional to light
    in.time = time;
    return in;
}

double variance(const cv::Mat& img, int channel) {
    cv::Mat c;
    cv::extractChannel(img, c, channel);
    cv::Scalar mean, sd;
    cv::meanStdDev(c, mean, sd);
    return sd[0] * sd[0];
}

TEST(SensorEffects, PhotonNoiseVarianceGrowsWithSignal) {
    SensorModel s;
    s.fullWellElectrons = 2000;
    s.readNoiseElectrons = 2;
    const cv::Mat dim = developFrame(flat(0.05f, 160, 120), s, linearInput());
    const cv::Mat bright = developFrame(flat(0.5f, 160, 120), s, linearInput());
    // Variance in grey levels: 255^2 (x / FW + r^2 / FW^2), ten times more
    // light, ten times the variance (the read noise is negligible here).
    const double predictedDim = 255.0 * 255.0 * (0.05 / 2000 + 4.0 / 2000 / 2000);
    const double predictedBright = 255.0 * 255.0 * (0.5 / 2000 + 4.0 / 2000 / 2000);
    EXPECT_NEAR(variance(dim, 1), predictedDim, 0.25 * predictedDim);
    EXPECT_NEAR(variance(bright, 1), predictedBright, 0.25 * predictedBright);
    EXPECT_GT(variance(bright, 1) / variance(dim, 1), 7.0);
}

TEST(SensorEffects, BlackLevelLiftsBlack) {
    SensorModel s;
    s.blackLevel = 0.04;
    const cv::Scalar m = cv::mean(developFrame(flat(0.0f), s, linearInput()));
    EXPECT_NEAR(m[1], 0.04 * 255, 0.6);
}

TEST(SensorEffects, LensVignettingDimsCornersByTheFraction) {
    SensorModel s;
    s.lensVignetting = 0.3;
    const cv::Mat out = developFrame(flat(0.8f, 101, 81), s, linearInput());
    const double centre = out.at<cv::Vec3b>(40, 50)[1];
    // The corner pixel's centre sits just inside the image corner (r < 1).
    const double r2 = (50.0 * 50.0 + 40.0 * 40.0) / (50.5 * 50.5 + 40.5 * 40.5);
    EXPECT_NEAR(out.at<cv::Vec3b>(0, 0)[1] / centre, 1 - 0.3 * r2, 0.01);
    EXPECT_NEAR(out.at<cv::Vec3b>(80, 100)[1] / centre, 1 - 0.3 * r2, 0.01);
}

TEST(SensorEffects, BayerDemosaicFringesASharpEdge) {
    // A grey slanted edge: without the mosaic every pixel stays grey; with
    // it, interpolating each colour from its own sites puts colour next to
    // the edge.
    cv::Mat img = flat(0.1f, 64, 64);
    for (int y = 0; y < 64; ++y)
        for (int x = 0; x < 64; ++x)
            if (x > 20 + 0.3 * y) img.at<cv::Vec3f>(y, x) = cv::Vec3f::all(0.9f);
    SensorModel s;
    s.tone = ToneCurve::Srgb;  // active, but no mosaic yet
    const auto maxChroma = [](const cv::Mat& out) {
        int worst = 0;
        for (int y = 2; y < out.rows - 2; ++y)
            for (int x = 2; x < out.cols - 2; ++x) {
                const cv::Vec3b p = out.at<cv::Vec3b>(y, x);
                worst = std::max({worst, std::abs(p[0] - p[1]), std::abs(p[2] - p[1])});
            }
        return worst;
    };
    EXPECT_LE(maxChroma(developFrame(img, s, linearInput())), 1);
    s.bayer = true;
    const cv::Mat mosaic = developFrame(img, s, linearInput());
    EXPECT_GT(maxChroma(mosaic), 40);
    // Away from the edge the flat areas stay grey.
    const cv::Vec3b far = mosaic.at<cv::Vec3b>(32, 60);
    EXPECT_LE(std::abs(far[0] - far[2]), 1);
}

TEST(SensorEffects, HotPixelsAreFixedAndAsMany) {
    SensorModel s;
    s.hotPixelFraction = 0.002;
    DevelopInput in = linearInput();
    const cv::Mat a = developFrame(flat(0.0f, 200, 100), s, in);
    in.frameSeed = 99;  // another frame, the same sensor
    const cv::Mat b = developFrame(flat(0.0f, 200, 100), s, in);
    cv::Mat grey;
    cv::extractChannel(a, grey, 1);
    const int hot = cv::countNonZero(grey > 60);
    EXPECT_GE(hot, 30);  // 40 drawn, a few coinciding
    EXPECT_LE(hot, 40);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0);
}

TEST(SensorEffects, ToneCurvesDiffer) {
    EXPECT_NEAR(toneEncode(ToneCurve::Srgb, 2.2, 0.5f), 0.7354f, 1e-3);
    EXPECT_NEAR(toneEncode(ToneCurve::Gamma, 2.2, 0.5f), std::pow(0.5f, 1 / 2.2f), 1e-5);
    // The filmic curve: darker shadows, brighter highlights than sRGB.
    EXPECT_LT(toneEncode(ToneCurve::Filmic, 2.2, 0.02f), toneEncode(ToneCurve::Srgb, 2.2, 0.02f) - 0.02f);
    EXPECT_GT(toneEncode(ToneCurve::Filmic, 2.2, 0.5f), toneEncode(ToneCurve::Srgb, 2.2, 0.5f) + 0.02f);
}

TEST(SensorEffects, AutoExposureDriftsUnlessLocked) {
    SensorModel s;
    s.tone = ToneCurve::Srgb;
    double lo = 1e9, hi = 0;
    s.exposure = AutoControl::Drift;
    for (int i = 0; i < 30; ++i) {
        const double m = cv::mean(developFrame(flat(0.2f), s, linearInput(i * 0.2)))[1];
        lo = std::min(lo, m);
        hi = std::max(hi, m);
    }
    EXPECT_GT(hi / lo, 1.08);
    s.exposure = AutoControl::Locked;
    EXPECT_EQ(cv::mean(developFrame(flat(0.2f), s, linearInput(0)))[1], cv::mean(developFrame(flat(0.2f), s, linearInput(3.1)))[1]);
}

TEST(SensorEffects, AutoExposureChasesTheContent) {
    SensorModel s;
    s.exposure = AutoControl::Chase;
    const double dark = cv::mean(developFrame(flat(0.04f), s, linearInput()))[1];
    const double bright = cv::mean(developFrame(flat(0.6f), s, linearInput()))[1];
    // 15 times the light; the controller closes 85% of the gap in log.
    EXPECT_NEAR(bright / dark, std::pow(15.0, 0.15), 0.05);
}

TEST(SensorEffects, WhiteBalanceChasesAGreenScene) {
    SensorModel s;
    s.whiteBalance = AutoControl::Chase;
    cv::Mat greenish(48, 64, CV_32FC3, cv::Scalar(0.2, 0.4, 0.2));
    const cv::Scalar m = cv::mean(developFrame(greenish, s, linearInput()));
    // Grey world pulls red and blue up: (0.4 / 0.2)^0.8 = 1.74 times.
    EXPECT_NEAR(m[0] / m[1], 0.5 * std::pow(2.0, 0.8), 0.03);
    EXPECT_NEAR(m[2] / m[1], 0.5 * std::pow(2.0, 0.8), 0.03);
    s.whiteBalance = AutoControl::Drift;
    const cv::Scalar a = cv::mean(developFrame(greenish, s, linearInput(0.0)));
    const cv::Scalar b = cv::mean(developFrame(greenish, s, linearInput(1.3)));
    EXPECT_GT(std::abs(a[2] / a[0] - b[2] / b[0]), 0.02);
}

// Mean |difference| between horizontally (dx = 1) or vertically adjacent
// pixels of the Cr channel.
double chromaActivity(const cv::Mat& bgr, bool horizontal) {
    cv::Mat ycc;
    cv::cvtColor(bgr, ycc, cv::COLOR_BGR2YCrCb);
    double sum = 0;
    int n = 0;
    for (int y = 0; y + 1 < ycc.rows; ++y)
        for (int x = 0; x + 1 < ycc.cols; ++x) {
            const int a = ycc.at<cv::Vec3b>(y, x)[1];
            const int b = horizontal ? ycc.at<cv::Vec3b>(y, x + 1)[1] : ycc.at<cv::Vec3b>(y + 1, x)[1];
            sum += std::abs(a - b);
            ++n;
        }
    return sum / n;
}

TEST(SensorEffects, ChromaSubsamplingHalvesChromaResolution) {
    // Red and blue one pixel wide: a pattern at the full chroma resolution,
    // along rows (columns alternate) and along columns (rows alternate).
    cv::Mat columns(32, 32, CV_8UC3), rows(32, 32, CV_8UC3);
    for (int y = 0; y < 32; ++y)
        for (int x = 0; x < 32; ++x) {
            columns.at<cv::Vec3b>(y, x) = x % 2 ? cv::Vec3b(200, 60, 40) : cv::Vec3b(40, 60, 200);
            rows.at<cv::Vec3b>(y, x) = y % 2 ? cv::Vec3b(200, 60, 40) : cv::Vec3b(40, 60, 200);
        }
    ASSERT_GT(chromaActivity(columns, true), 50);
    // 4:2:2 averages chroma over pixel pairs along the row: the column
    // pattern's chroma is gone, the row pattern's kept.
    EXPECT_LT(chromaActivity(subsampleChroma(columns, ChromaFormat::Yuyv422), true), 5);
    EXPECT_GT(chromaActivity(subsampleChroma(rows, ChromaFormat::Yuyv422), false), 50);
    // 4:2:0 halves it both ways.
    EXPECT_LT(chromaActivity(subsampleChroma(columns, ChromaFormat::Nv12), true), 5);
    EXPECT_LT(chromaActivity(subsampleChroma(rows, ChromaFormat::Nv12), false), 5);
    // A flat colour comes back as it was (the encoder matches OpenCV's decoders).
    const cv::Mat flatColour(16, 16, CV_8UC3, cv::Scalar(30, 180, 90));
    EXPECT_LE(cv::norm(subsampleChroma(flatColour, ChromaFormat::Nv12), flatColour, cv::NORM_INF), 3);
    EXPECT_LE(cv::norm(subsampleChroma(flatColour, ChromaFormat::Yuyv422), flatColour, cv::NORM_INF), 3);
}

TEST(SensorEffects, JpegShowsBlockArtefacts) {
    // Smooth ramps with a little noise: no 8x8 structure of their own.
    cv::Mat img(96, 128, CV_8UC3);
    cv::RNG rng(3);
    for (int y = 0; y < img.rows; ++y)
        for (int x = 0; x < img.cols; ++x)
            for (int c = 0; c < 3; ++c)
                img.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uchar>(60 + 0.9 * x + 0.6 * y * (c + 1) / 2 + rng.gaussian(3));
    const double before = blockiness(img);
    EXPECT_NEAR(before, 1.0, 0.1);
    const double q70 = blockiness(jpegRoundTrip(img, 70));
    const double q95 = blockiness(jpegRoundTrip(img, 95));
    EXPECT_GT(q70, 1.3);
    EXPECT_GT(q70, q95);
}

}  // namespace
}  // namespace keystone::sim
