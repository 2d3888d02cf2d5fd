// The planar tracker over scenes beyond its defaults (thin green frames,
// small cameras, green content and a green poster, a hand, lens distortion,
// a bright room): lock rate, corner error against the simulator's truth,
// wrong locks (a tracking frame with a corner over 2 px off) and the median
// per-frame time (thread CPU time), one core. Each case's frames are rendered once; every
// benchmark iteration runs a fresh tracker over the whole sequence.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <ctime>
#include <map>
#include <opencv2/core/utility.hpp>
#include <vector>

#include "sim/evaluation.hpp"
#include "tests/planar/scenes.hpp"

namespace kv = keystone::vision;
namespace ks = keystone::sim;
namespace ps = keystone::planar_scenes;

namespace {

enum class Overlay { None, Poster, Hand };

struct Case {
    const char* label;
    const char* scenario;
    int width;
    double noise;
    ps::SceneChange change;
    Overlay overlay = Overlay::None;
};

const std::vector<Case>& cases() {
    static const std::vector<Case> c = {
        {"handheld 640 green 12", "handheld", 640, 2, {}},
        {"handheld 640 green 8", "handheld", 640, 2, {.greenFramePx = 8}},
        {"handheld 640 green 4", "handheld", 640, 2, {.greenFramePx = 4}},
        {"pan 320 green 12", "pan", 320, 2, {}},
        {"pan 320 green 8", "pan", 320, 2, {.greenFramePx = 8}},
        {"handheld 320 green 8", "handheld", 320, 2, {.greenFramePx = 8}},
        {"handheld 320 green 4", "handheld", 320, 2, {.greenFramePx = 4}},
        {"sweep 640 green 8 content+poster", "sweep", 640, 2, {.greenFramePx = 8, .greenContentToEdge = true},
         Overlay::Poster},
        {"handheld 640 green 8 hand", "handheld", 640, 2, {.greenFramePx = 8}, Overlay::Hand},
        {"still 640 k1 -0.3", "still", 640, 2, {.k1 = -0.3}},
        {"still 640 ambient 0.5", "still", 640, 2, {.ambient = 0.5}},
    };
    return c;
}

struct Sequence {
    ks::Scenario scene;
    std::vector<cv::Mat> frames;
};

const Sequence& sequence(size_t index) {
    static std::map<size_t, Sequence> cache;
    auto it = cache.find(index);
    if (it != cache.end()) return it->second;
    const Case& c = cases()[index];
    Sequence s{ps::makeScene(c.scenario, c.width, 60, c.noise, 7, c.change), {}};
    for (int i = 0; i < s.scene.frameCount(); ++i) {
        cv::Mat f = s.scene.renderFrame(i);
        if (c.overlay == Overlay::Poster) ps::drawPoster(&f);
        if (c.overlay == Overlay::Hand && i >= 25 && i < 40) ps::drawHand(&f, (i - 25) / 15.0);
        s.frames.push_back(f);
    }
    return cache.emplace(index, std::move(s)).first->second;
}

// This thread's CPU time: the per-frame figure holds on a loaded machine.
double threadCpuMs() {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

void BM_Envelope(benchmark::State& state) {
    cv::setNumThreads(1);
    const size_t index = static_cast<size_t>(state.range(0));
    const Sequence& s = sequence(index);
    state.SetLabel(cases()[index].label);
    int judged = 0, tracked = 0, wrong = 0;
    double cornerSum = 0, cornerMax = 0;
    std::vector<double> ms;
    for (auto _ : state) {
        kv::PlanarTracker tracker(s.scene.rig.pair(), ks::trackerConfigFor(s.scene));
        judged = tracked = wrong = 0;
        cornerSum = cornerMax = 0;
        ms.clear();
        for (int i = 0; i < s.scene.frameCount(); ++i) {
            const double t0 = threadCpuMs();
            const kv::TrackResult r = tracker.process(s.frames[static_cast<size_t>(i)], i / s.scene.frameRate);
            ms.push_back(threadCpuMs() - t0);
            if (i < 15) continue;
            ++judged;
            if (r.state != kv::TrackState::Tracking || !r.plane) continue;
            ++tracked;
            const double e = ks::cornerErrorPx(s.scene.rig.pair(), *r.plane, s.scene.truthPlane(i));
            cornerSum += e;
            cornerMax = std::max(cornerMax, e);
            wrong += e > 2.0;
        }
    }
    std::sort(ms.begin(), ms.end());
    state.counters["locked"] = static_cast<double>(tracked) / std::max(1, judged);
    state.counters["corner_mean"] = tracked ? cornerSum / tracked : 0;
    state.counters["corner_max"] = cornerMax;
    state.counters["wrong"] = wrong;
    state.counters["ms_median"] = ms.empty() ? 0 : ms[ms.size() / 2];
}

}  // namespace

BENCHMARK(BM_Envelope)->DenseRange(0, 10)->Iterations(1)->Unit(benchmark::kMillisecond);
