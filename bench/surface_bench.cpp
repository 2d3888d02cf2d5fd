// The non-planar calibration's cost at the seed's sizes: one simulated
// 1024x768 capture of a 28x21 (and 19x13) board on a concave cylinder, then
// per iteration what `keystone-tool fit-surface` does after decoding: detect
// the corners, fit R and R^-1, find the rectangle and build the 854x480 map
// (FitSurface), or the fit alone from the detected corners (FitOnly).
#include <benchmark/benchmark.h>

#include <opencv2/core/utility.hpp>

#include "sim/checkerboard_cases.hpp"
#include "vision/surface/checkerboard.hpp"
#include "vision/surface/surface_fit.hpp"

namespace ks = keystone::sim;
namespace kvs = keystone::vision::surface;

namespace {

struct Case {
    cv::Mat capture;
    kvs::CheckerboardPattern pattern;
    cv::Size projector;
};

Case makeCase(cv::Size inner) {
    const ks::CheckerboardCase c = ks::checkerboardHardCase("cylinder");
    const ks::CheckerboardCapture capture(c.scene);
    Case out;
    out.projector = cv::Size(c.scene.projectors[0].model.width, c.scene.projectors[0].model.height);
    out.pattern = kvs::makeCheckerboardPattern(out.projector, inner);
    out.capture = capture.render({out.pattern.image}, 1);
    return out;
}

kvs::SurfaceFit fit(const Case& c, const std::vector<cv::Point2d>& seen) {
    kvs::ProjectorCorners pc;
    pc.projector = c.projector;
    pc.projected = c.pattern.corners;
    pc.seen = seen;
    return kvs::fitSurface({pc}, c.pattern.inner, {1280, 720}, c.capture.size());
}

void BM_FitSurface(benchmark::State& state) {
    cv::setNumThreads(1);
    const Case c = makeCase({static_cast<int>(state.range(0)), static_cast<int>(state.range(1))});
    bool ok = true;
    for (auto _ : state) {
        const auto d = kvs::detectCheckerboard(c.capture, c.pattern.inner);
        ok = ok && d.found && fit(c, d.corners).ok;
    }
    state.counters["ok"] = ok;
}
BENCHMARK(BM_FitSurface)->Args({19, 13})->Args({28, 21})->Unit(benchmark::kMillisecond);

void BM_FitOnly(benchmark::State& state) {
    cv::setNumThreads(1);
    const Case c = makeCase({static_cast<int>(state.range(0)), static_cast<int>(state.range(1))});
    const auto d = kvs::detectCheckerboard(c.capture, c.pattern.inner);
    if (!d.found) {
        state.SkipWithError("board not found");
        return;
    }
    double rms = 0;
    for (auto _ : state) rms = fit(c, d.corners).mappings.at(0).rmsCameraPx;
    state.counters["rms_camera_px"] = rms;
}
BENCHMARK(BM_FitOnly)->Args({19, 13})->Args({28, 21})->Unit(benchmark::kMillisecond);

}  // namespace
