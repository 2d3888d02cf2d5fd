// What recording costs the frame path: the loop's side (Recorder::addFrame,
// handing a frame to the worker, or dropping it when the worker is behind)
// against the PNG encoding of a 640x480 frame that used to run there. The
// hand-over shares the frame by reference count, so its cost does not
// depend on the frame's size: the accepted case uses a small frame, so the
// worker keeps up and no frame is dropped.
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/event_loop.hpp"
#include "daemon/recorder.hpp"
#include "daemon/worker.hpp"

namespace {

using namespace keystone;

cv::Mat cameraFrame() {
    cv::Mat frame(480, 640, CV_8UC3);
    cv::randu(frame, 0, 255);
    cv::GaussianBlur(frame, frame, {0, 0}, 3);  // closer to a camera's picture than noise
    return frame;
}

// range(0): 0 - every frame accepted (small frames, deep queue);
// 1 - 640x480 frames with 3 in flight, nearly all dropped.
void BM_RecordFrameOnTheLoop(benchmark::State& state) {
    const bool dropping = state.range(0) == 1;
    char tmpl[] = "/tmp/keystone-bench-XXXXXX";
    const std::string dir = ::mkdtemp(tmpl);
    daemon::EventLoop loop;
    const size_t depth = dropping ? 3 : 1 << 16;
    daemon::Worker worker(loop, depth);
    auto fd = std::make_shared<drivers::UniqueFd>(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
    {
        daemon::Recorder recorder(worker, fd, dir, depth, [](const std::string&) {});
        const cv::Mat frame = dropping ? cameraFrame() : cv::Mat(8, 8, CV_8UC3, cv::Scalar(1, 2, 3));
        // The frame is shared with the worker by reference count, as the
        // daemon does (a source delivers each frame in a buffer of its own).
        for (auto _ : state) recorder.addFrame(frame);
        state.counters["dropped"] = static_cast<double>(recorder.dropped());
    }
    std::filesystem::remove_all(dir);
}
BENCHMARK(BM_RecordFrameOnTheLoop)->Arg(0)->Iterations(20000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_RecordFrameOnTheLoop)->Arg(1)->Unit(benchmark::kMicrosecond);

void BM_EncodeFramePng(benchmark::State& state) {
    const cv::Mat frame = cameraFrame();
    for (auto _ : state) benchmark::DoNotOptimize(daemon::encodePng(frame, "bench").size());
}
BENCHMARK(BM_EncodeFramePng)->Unit(benchmark::kMillisecond);

}  // namespace
