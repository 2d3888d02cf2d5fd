// Per-stage timings of the planar pipeline on a simulated 640x480 (and
// 320x240) frame, float and fixed point. Single-threaded, as the daemon runs.
#include <benchmark/benchmark.h>

#include <opencv2/core/utility.hpp>

#include "sim/scenario.hpp"
#include "vision/planar/tracker.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

struct Fixture {
    ks::Scenario scene;
    cv::Mat frame;
    kv::PlaneState truth;
    kv::GreenEdges edges;

    explicit Fixture(int width) : scene(make(width)) {
        cv::setNumThreads(1);
        frame = scene.renderFrame(0);
        truth = kv::PlaneState::fromPlane(scene.truthPlane(0));
        edges.compute(frame);
    }
    static ks::Scenario make(int width) {
        ks::ScenarioOptions o;
        o.cameraWidth = width;
        o.cameraHeight = width * 3 / 4;
        o.frames = 30;
        return ks::makeScenario("handheld", o);
    }
};

Fixture& fixture(int width) {
    static Fixture vga(640), qvga(320);
    return width == 640 ? vga : qvga;
}

void BM_EdgeMap(benchmark::State& state) {
    auto& f = fixture(static_cast<int>(state.range(0)));
    kv::GreenEdges edges;
    for (auto _ : state) {
        edges.compute(f.frame);
        benchmark::DoNotOptimize(edges.dilated().data);
    }
}

template <typename S>
void BM_Likelihood(benchmark::State& state) {
    auto& f = fixture(static_cast<int>(state.range(0)));
    kv::ParticleFilter<S> pf(f.scene.rig.pair(), {});
    pf.reset(f.truth);
    for (auto _ : state) {
        pf.predict();
        benchmark::DoNotOptimize(pf.update(f.edges.dilatedView()));
    }
    state.counters["particles"] = pf.size();
}

template <typename S>
void BM_Resample(benchmark::State& state) {
    auto& f = fixture(640);
    kv::ParticleFilter<S> pf(f.scene.rig.pair(), {});
    pf.reset(f.truth);
    pf.update(f.edges.dilatedView());
    for (auto _ : state) pf.resample();
}

void BM_Refinement(benchmark::State& state) {
    auto& f = fixture(static_cast<int>(state.range(0)));
    kv::EdgeRefiner refiner(f.scene.rig.pair(), {});
    kv::PlaneState start = f.truth;
    start.p += 0.01;
    for (auto _ : state) benchmark::DoNotOptimize(refiner.refine(f.frame, start));
}

void BM_Correction(benchmark::State& state) {
    auto& f = fixture(640);
    for (auto _ : state)
        benchmark::DoNotOptimize(kv::computeCorrection(f.scene.rig.pair(), f.truth.toPlane(), 640, 360, 12));
}

void BM_TrackFrame(benchmark::State& state) {
    auto& f = fixture(static_cast<int>(state.range(0)));
    kv::TrackerConfig cfg;
    cfg.scalar = state.range(1) ? kv::FilterScalar::Fixed : kv::FilterScalar::Float;
    kv::PlanarTracker tracker(f.scene.rig.pair(), cfg);
    std::vector<cv::Mat> frames;
    for (int i = 0; i < 30; ++i) frames.push_back(f.scene.renderFrame(i));
    for (int i = 0; i < 5; ++i) tracker.process(frames[static_cast<size_t>(i)], i / 30.0);
    int i = 5;
    for (auto _ : state) {
        benchmark::DoNotOptimize(tracker.process(frames[static_cast<size_t>(i % 30)], i / 30.0));
        ++i;
    }
}

}  // namespace

BENCHMARK(BM_EdgeMap)->Arg(640)->Arg(320)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Likelihood<float>)->Arg(640)->Arg(320)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Likelihood<kv::Q16>)->Arg(640)->Arg(320)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Resample<float>)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Resample<kv::Q16>)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Refinement)->Arg(640)->Arg(320)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Correction)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_TrackFrame)->Args({640, 0})->Args({640, 1})->Args({320, 0})->Unit(benchmark::kMicrosecond);
