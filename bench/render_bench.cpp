// Renderer cost per frame: GL homography warp (with readback, and drawn only
// up to glFinish), GL map warp, and the CPU renderer beside them, at the
// pico-projector's 854x480 and at 1080p. The content is 1280x720.
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>

#include "gl/cpu_renderer.hpp"
#include "gl/test_pattern.hpp"
#ifdef KEYSTONE_HAVE_EGL
#include "gl/egl_context.hpp"
#include "gl/gl_renderer.hpp"
#endif

namespace {

using namespace keystone::gl;

const cv::Size kContent(1280, 720);

// A keystone trapezoid filling most of the output.
Eigen::Matrix3d keystoneHomography(cv::Size out) {
    const double w = out.width, h = out.height;
    const cv::Point2f src[4] = {{0, 0}, {float(kContent.width - 1), 0},
                                {float(kContent.width - 1), float(kContent.height - 1)}, {0, float(kContent.height - 1)}};
    const cv::Point2f dst[4] = {{float(0.18 * w), float(0.05 * h)}, {float(0.84 * w), float(0.02 * h)},
                                {float(0.98 * w), float(0.97 * h)}, {float(0.03 * w), float(0.92 * h)}};
    const cv::Mat H = cv::getPerspectiveTransform(src, dst);
    Eigen::Matrix3d E;
    for (int i = 0; i < 9; ++i) E(i / 3, i % 3) = H.at<double>(i / 3, i % 3);
    return E;
}

// A mild barrel-like map over the whole output.
void bulgeMap(cv::Size out, cv::Mat& mapX, cv::Mat& mapY) {
    mapX.create(out, CV_32FC1);
    mapY.create(out, CV_32FC1);
    for (int y = 0; y < out.height; ++y)
        for (int x = 0; x < out.width; ++x) {
            const double dx = 2.0 * x / out.width - 1, dy = 2.0 * y / out.height - 1;
            const double k = 1.0 + 0.15 * (dx * dx + dy * dy);
            mapX.at<float>(y, x) = float((dx * k * 0.5 + 0.5) * (kContent.width - 1));
            mapY.at<float>(y, x) = float((dy * k * 0.5 + 0.5) * (kContent.height - 1));
        }
}

cv::Size sizeArg(const benchmark::State& state) {
    return {static_cast<int>(state.range(0)), static_cast<int>(state.range(1))};
}

enum class Mode { Readback, FinishOnly };

void runFrames(benchmark::State& state, Renderer& r, cv::Size out, Mode mode) {
    cv::Mat frame;
    r.draw(out);  // first-frame allocation outside the timing
    r.readback(frame);
    for (auto _ : state) {
        r.draw(out);
        if (mode == Mode::Readback) r.readback(frame);
        else r.finish();
        benchmark::DoNotOptimize(frame.data);
    }
    state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_CpuHomography(benchmark::State& state) {
    const cv::Size out = sizeArg(state);
    CpuRenderer r;
    r.setContent(makeTestPattern(TestPattern::ColourBars, kContent));
    r.setHomography(keystoneHomography(out));
    runFrames(state, r, out, Mode::Readback);
}

void BM_CpuMap(benchmark::State& state) {
    const cv::Size out = sizeArg(state);
    cv::Mat mx, my;
    bulgeMap(out, mx, my);
    CpuRenderer r;
    r.setContent(makeTestPattern(TestPattern::ColourBars, kContent));
    r.setMap(mx, my);
    runFrames(state, r, out, Mode::Readback);
}

#ifdef KEYSTONE_HAVE_EGL
// One EGL context for the whole run; nullopt (and every GL benchmark
// skipped with a message) where EGL is unavailable.
const EglContext* glContext(std::string& why) {
    static std::optional<EglContext> ctx;
    static std::string error;
    static bool tried = false;
    if (!tried) {
        tried = true;
        try {
            ctx.emplace(EglContext::surfaceless());
        } catch (const std::exception& e) {
            error = e.what();
        }
    }
    why = error;
    return ctx ? &*ctx : nullptr;
}

void glHomography(benchmark::State& state, Mode mode) {
    std::string why;
    const EglContext* ctx = glContext(why);
    if (!ctx) {
        state.SkipWithError(why.c_str());
        return;
    }
    const cv::Size out = sizeArg(state);
    GlRenderer r(*ctx);
    r.setContent(makeTestPattern(TestPattern::ColourBars, kContent));
    r.setHomography(keystoneHomography(out));
    runFrames(state, r, out, mode);
}

void BM_GlHomography(benchmark::State& state) { glHomography(state, Mode::Readback); }
void BM_GlHomographyNoReadback(benchmark::State& state) { glHomography(state, Mode::FinishOnly); }

void BM_GlMap(benchmark::State& state) {
    std::string why;
    const EglContext* ctx = glContext(why);
    if (!ctx) {
        state.SkipWithError(why.c_str());
        return;
    }
    const cv::Size out = sizeArg(state);
    cv::Mat mx, my;
    bulgeMap(out, mx, my);
    GlRenderer r(*ctx);
    r.setContent(makeTestPattern(TestPattern::ColourBars, kContent));
    r.setMap(mx, my);
    runFrames(state, r, out, Mode::Readback);
}

// A new content frame every output frame (video): upload + draw + finish.
void BM_GlHomographyWithUpload(benchmark::State& state) {
    std::string why;
    const EglContext* ctx = glContext(why);
    if (!ctx) {
        state.SkipWithError(why.c_str());
        return;
    }
    const cv::Size out = sizeArg(state);
    const cv::Mat frames[2] = {makeTestPattern(TestPattern::ColourBars, kContent),
                               makeTestPattern(TestPattern::Checkerboard, kContent)};
    GlRenderer r(*ctx);
    r.setHomography(keystoneHomography(out));
    r.setContent(frames[0]);
    r.draw(out);
    r.finish();
    int i = 0;
    for (auto _ : state) {
        r.setContent(frames[++i % 2]);
        r.draw(out);
        r.finish();
    }
}

BENCHMARK(BM_GlHomography)->Args({854, 480})->Args({1920, 1080})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_GlHomographyNoReadback)->Args({854, 480})->Args({1920, 1080})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_GlMap)->Args({854, 480})->Args({1920, 1080})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_GlHomographyWithUpload)->Args({854, 480})->Unit(benchmark::kMillisecond)->UseRealTime();
#endif

BENCHMARK(BM_CpuHomography)->Args({854, 480})->Args({1920, 1080})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CpuMap)->Args({854, 480})->Args({1920, 1080})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
