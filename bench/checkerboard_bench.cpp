// The checkerboard detector against OpenCV's two detectors on the same
// images, one core: the simulated hard cases at 1024x768 (boards 14x9,
// 19x13, 28x21) and OpenCV's own sample photographs (9x6), when installed.
// Each benchmark iteration detects every image of its set once; the
// counters give the median CPU time per image (ms), how many were found, and the
// accuracy (RMS against the simulator's truth; for the photographs the mean
// distance to OpenCV's classic corners refined by cornerSubPix 11x11).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <ctime>
#include <cmath>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <vector>

#include "sim/checkerboard_cases.hpp"
#include "vision/surface/checkerboard.hpp"

namespace ks = keystone::sim;
namespace kvs = keystone::vision::surface;

namespace {

struct Image {
    cv::Mat gray;
    cv::Size inner;
    std::vector<cv::Point2d> truth;  // simulator truth or OpenCV's reference; empty when none
    bool truthIsSim = false;
};

std::vector<Image> simImages() {
    std::vector<Image> out;
    for (const auto& c : ks::checkerboardHardCases()) {
        const ks::CheckerboardCapture capture(c.scene);
        for (const cv::Size inner : {cv::Size(14, 9), cv::Size(19, 13), cv::Size(28, 21)}) {
            const auto pattern = kvs::makeCheckerboardPattern({1024, 768}, inner);
            Image im;
            cv::cvtColor(capture.render({pattern.image}, 7), im.gray, cv::COLOR_BGR2GRAY);
            im.inner = inner;
            im.truthIsSim = true;
            for (const auto& t : capture.projectorToCamera(0, pattern.corners)) im.truth.push_back(t ? *t : cv::Point2d(-1e9, -1e9));
            out.push_back(std::move(im));
        }
    }
    return out;
}

bool classic(const cv::Mat& gray, cv::Size inner, std::vector<cv::Point2f>& c) {
    if (!cv::findChessboardCorners(gray, inner, c, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) return false;
    cv::cornerSubPix(gray, c, {11, 11}, {-1, -1}, {cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.01});
    return true;
}

std::vector<Image> photoImages() {
    std::vector<Image> out;
    const std::filesystem::path dir = "/usr/share/doc/opencv-doc/examples/data";
    for (const char* side : {"left", "right"})
        for (int i = 1; i <= 14; ++i) {
            char name[32];
            std::snprintf(name, sizeof name, "%s%02d.jpg", side, i);
            Image im;
            im.gray = cv::imread((dir / name).string(), cv::IMREAD_GRAYSCALE);
            if (im.gray.empty()) continue;
            im.inner = {9, 6};
            std::vector<cv::Point2f> ref;
            if (classic(im.gray, im.inner, ref))
                for (const auto& r : ref) im.truth.emplace_back(r);
            out.push_back(std::move(im));
        }
    return out;
}

const std::vector<Image>& imageSet(int set) {
    static const std::vector<Image> sim = simImages();
    static const std::vector<Image> photos = photoImages();
    return set == 0 ? sim : photos;
}

// Error of the corners found against the image's truth: RMS in pattern
// order (simulator), or the mean distance to the nearest reference corner
// (photographs, whose reference order starts at either end).
double error(const Image& im, const std::vector<cv::Point2d>& found, bool ordered) {
    if (im.truth.empty() || found.size() != im.truth.size()) return NAN;
    double sum = 0;
    for (size_t k = 0; k < found.size(); ++k) {
        double e = 0;
        if (ordered) {
            e = cv::norm(found[k] - im.truth[k]);
            sum += e * e;
        } else {
            e = 1e9;
            for (const auto& t : im.truth) e = std::min(e, cv::norm(found[k] - t));
            sum += e;
        }
    }
    return ordered ? std::sqrt(sum / static_cast<double>(found.size())) : sum / static_cast<double>(found.size());
}

// This thread's CPU time: the machine is shared, so wall time per image
// would count other processes' time too.
double threadCpuMs() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

enum class Detector { Ours, Classic, Sb };

void run(benchmark::State& state, Detector which) {
    cv::setNumThreads(1);
    const auto& images = imageSet(static_cast<int>(state.range(0)));
    if (images.empty()) {
        state.SkipWithError("no images (opencv-doc's sample photographs not installed)");
        return;
    }
    std::vector<double> ms;
    int found = 0;
    double errSum = 0;
    int errCount = 0;
    bool first = true;
    for (auto _ : state) {
        for (const Image& im : images) {
            std::vector<cv::Point2d> corners;
            bool ok = false;
            const double t0 = threadCpuMs();
            if (which == Detector::Ours) {
                const auto d = kvs::detectCheckerboard(im.gray, im.inner);
                ok = d.found;
                corners = d.corners;
            } else {
                std::vector<cv::Point2f> c;
                ok = which == Detector::Classic ? classic(im.gray, im.inner, c) : cv::findChessboardCornersSB(im.gray, im.inner, c);
                for (const auto& p : c) corners.emplace_back(p);
            }
            ms.push_back(threadCpuMs() - t0);
            if (!first) continue;
            found += ok;
            if (ok) {
                // OpenCV orders from either end: compare by nearest for it.
                const double e = error(im, corners, im.truthIsSim && which == Detector::Ours);
                if (std::isfinite(e)) {
                    errSum += im.truthIsSim && which == Detector::Ours ? e * e : e;
                    ++errCount;
                }
            }
        }
        first = false;
    }
    std::nth_element(ms.begin(), ms.begin() + static_cast<ptrdiff_t>(ms.size() / 2), ms.end());
    state.counters["images"] = static_cast<double>(images.size());
    state.counters["found"] = found;
    state.counters["median_ms"] = ms[ms.size() / 2];
    if (errCount) state.counters["err_px"] = which == Detector::Ours && images.front().truthIsSim ? std::sqrt(errSum / errCount) : errSum / errCount;
}

void BM_CheckerboardOurs(benchmark::State& s) { run(s, Detector::Ours); }
void BM_CheckerboardOpenCvClassic(benchmark::State& s) { run(s, Detector::Classic); }
void BM_CheckerboardOpenCvSB(benchmark::State& s) { run(s, Detector::Sb); }

// The largest board, 28x21 at 1024x768, on the hardest-lit case.
void BM_CheckerboardOurs28x21(benchmark::State& state) {
    cv::setNumThreads(1);
    const ks::CheckerboardCapture capture(ks::checkerboardHardCase("hotspot").scene);
    const auto pattern = kvs::makeCheckerboardPattern({1024, 768}, {28, 21});
    cv::Mat gray;
    cv::cvtColor(capture.render({pattern.image}, 7), gray, cv::COLOR_BGR2GRAY);
    bool found = false;
    for (auto _ : state) {
        const auto d = kvs::detectCheckerboard(gray, {28, 21});
        found = d.found;
        benchmark::DoNotOptimize(d.corners.data());
    }
    state.counters["found"] = found;
}

}  // namespace

// Argument: 0 = simulated hard cases, 1 = OpenCV's sample photographs.
BENCHMARK(BM_CheckerboardOurs)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_CheckerboardOpenCvClassic)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_CheckerboardOpenCvSB)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_CheckerboardOurs28x21)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime();
