// What the calibration check costs the tracker per frame (one frame's edge
// points into the normal equations, the verdict, and now and then a kept
// pose), and what `calibrate refine` costs, on a simulated 640x480 frame.
#include <benchmark/benchmark.h>

#include <opencv2/core/utility.hpp>
#include <string>
#include <vector>

#include "sim/scenario.hpp"
#include "vision/planar/calibration_drift.hpp"
#include "vision/planar/refine.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

struct DriftFixture {
    kv::ProCamPair pair;
    std::array<Eigen::Vector3d, 8> lines;
    std::vector<std::vector<kv::DriftPoint>> points;  // per frame
    std::vector<kv::PlaneState> planes;

    DriftFixture() {
        cv::setNumThreads(1);
        ks::ScenarioOptions o;
        o.frames = 60;
        o.effects = "knock_yaw=0.3";
        const ks::Scenario scene = ks::makeScenario("handheld", o);
        pair = scene.calibrationPair();
        kv::EdgeRefiner refiner(pair, {});
        lines = refiner.projectorLines();
        for (int i = 0; i < scene.frameCount(); i += 1) {
            const auto r = refiner.refine(scene.renderFrame(i), kv::PlaneState::fromPlane(scene.truthPlane(i)));
            if (!r.ok) continue;
            std::vector<kv::DriftPoint> p;
            for (const auto& obs : refiner.observations()) p.push_back({obs.point, obs.line});
            points.push_back(std::move(p));
            planes.push_back(r.state);
        }
    }
};

DriftFixture& fixture() {
    static DriftFixture f;
    return f;
}

void BM_DriftAddFrame(benchmark::State& state) {
    auto& f = fixture();
    kv::CalibrationDrift drift(f.pair, f.lines, {});
    size_t i = 0;
    for (auto _ : state) {
        drift.add(f.points[i], f.planes[i]);
        i = (i + 1) % f.points.size();
    }
    state.counters["points"] = static_cast<double>(f.points[0].size());
}

void BM_DriftEstimate(benchmark::State& state) {
    auto& f = fixture();
    kv::CalibrationDrift drift(f.pair, f.lines, {});
    for (size_t i = 0; i < f.points.size(); ++i) drift.add(f.points[i], f.planes[i]);
    for (auto _ : state) benchmark::DoNotOptimize(drift.estimate());
}

void BM_DriftRefine(benchmark::State& state) {
    auto& f = fixture();
    kv::DriftConfig config;
    config.storeStride = 1;
    config.storeMinPoseChange = 0;
    kv::CalibrationDrift drift(f.pair, f.lines, config);
    for (size_t i = 0; i < f.points.size(); ++i) drift.add(f.points[i], f.planes[i]);
    const kv::DriftSamples samples = drift.samples();
    config.maxRefineTurnSigmaDeg = 10;
    config.maxRefineShiftSigmaMm = 100;
    std::string why;
    for (auto _ : state) benchmark::DoNotOptimize(kv::refineCalibration(samples, config, &why));
    state.counters["poses"] = static_cast<double>(samples.frames.size());
}

}  // namespace

BENCHMARK(BM_DriftAddFrame)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DriftEstimate)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DriftRefine)->Unit(benchmark::kMillisecond);
