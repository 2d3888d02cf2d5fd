// The checkerboard detector against OpenCV's two detectors on the same
// images, one core: the simulated hard cases at 1024x768 (boards 14x9,
// 19x13, 28x21) and OpenCV's own sample photographs (9x6), when installed.
// The three detectors run side by side, image by image (see
// BM_CheckerboardSideBySide); the counters give each one's median CPU time
// per image (ms), how many were found, the accuracy (RMS against the
// simulator's truth; for the photographs the mean distance to OpenCV's
// classic corners refined by cornerSubPix 11x11) and the ratio of our time
// to classic's, per image and over the set. Run it pinned to one core:
// `taskset -c 1 keystone-bench --benchmark_filter=Checkerboard`.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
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
    std::string name;  // the photograph's file name, or the case and board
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
            im.name = c.name + "_" + std::to_string(inner.width) + "x" + std::to_string(inner.height);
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
            im.name = std::string(name, name + std::strlen(name) - 4);
            std::vector<cv::Point2f> ref;
            if (classic(im.gray, im.inner, ref))
                for (const auto& r : ref) im.truth.emplace_back(r);
            out.push_back(std::move(im));
        }
    return out;
}

const std::vector<Image>& imageSet(int set) {
    if (set == 0) {
        static const std::vector<Image> sim = simImages();
        return sim;
    }
    static const std::vector<Image> photos = photoImages();
    return photos;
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

// The three detectors side by side: each iteration runs ours and classic
// (and SB, in the first iteration only: at about 100 ms per image it
// would take most of the run) on every image of the set, image by image, in
// an order that rotates from one iteration to the next (so none always runs
// first, on a cold cache, or always right after another's allocations).
// Each detection is timed by this thread's CPU time. Interleaved, a change
// in the machine's load during the run falls on the detectors alike,
// instead of on whichever detector ran its whole set then.
//
// Counters: per detector the median over the images of each image's
// median time (ms), found and error (first iteration); the ratio of our
// median to classic's (`ratio`, the gate: at most 0.5), the median
// of the per-image ratios (`ratio_img`, each image's median time ours over
// classic's) and their spread (`ratio_max`, the worst image), and per image
// its ratio (`r:NAME`).
enum Detector { kOurs, kClassic, kSb, kDetectors };

double median(std::vector<double> v) {
    if (v.empty()) return NAN;
    std::nth_element(v.begin(), v.begin() + static_cast<ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
}

void BM_CheckerboardSideBySide(benchmark::State& state) {
    cv::setNumThreads(1);
    const auto& images = imageSet(static_cast<int>(state.range(0)));
    if (images.empty()) {
        state.SkipWithError("no images (opencv-doc's sample photographs not installed)");
        return;
    }
    // ms[detector][image]: the image's times, one per iteration.
    std::vector<std::vector<std::vector<double>>> ms(kDetectors, std::vector<std::vector<double>>(images.size()));
    int found[kDetectors] = {};
    double errSum[kDetectors] = {};
    int errCount[kDetectors] = {};
    int iteration = 0;
    for (auto _ : state) {
        for (size_t i = 0; i < images.size(); ++i) {
            const Image& im = images[i];
            for (int k = 0; k < kDetectors; ++k) {
                const int which = (k + iteration + static_cast<int>(i)) % kDetectors;
                if (which == kSb && iteration > 0) continue;
                std::vector<cv::Point2d> corners;
                bool ok = false;
                const double t0 = threadCpuMs();
                if (which == kOurs) {
                    const auto d = kvs::detectCheckerboard(im.gray, im.inner);
                    ok = d.found;
                    corners = d.corners;
                } else {
                    std::vector<cv::Point2f> c;
                    ok = which == kClassic ? classic(im.gray, im.inner, c) : cv::findChessboardCornersSB(im.gray, im.inner, c);
                    for (const auto& p : c) corners.emplace_back(p);
                }
                ms[static_cast<size_t>(which)][i].push_back(threadCpuMs() - t0);
                if (iteration > 0 || !ok) continue;
                ++found[which];
                // RMS in pattern order for ours against the simulator (the
                // labels are checked too); OpenCV orders from either end,
                // and the photographs' reference is OpenCV's: by nearest.
                const bool ordered = im.truthIsSim && which == kOurs;
                const double e = error(im, corners, ordered);
                if (std::isfinite(e)) {
                    errSum[which] += ordered ? e * e : e;
                    ++errCount[which];
                }
            }
        }
        ++iteration;
    }
    static const char* const kNames[kDetectors] = {"ours", "classic", "sb"};
    std::vector<double> perImage[kDetectors];
    for (int d = 0; d < kDetectors; ++d) {
        for (const auto& t : ms[static_cast<size_t>(d)]) perImage[d].push_back(median(t));
        state.counters[std::string(kNames[d]) + "_ms"] = median(perImage[d]);
        state.counters[std::string(kNames[d]) + "_found"] = found[d];
        // (On the photographs classic is the reference itself.)
        if (errCount[d] && (d != kClassic || images.front().truthIsSim))
            state.counters[std::string(kNames[d]) + "_err"] =
                d == kOurs && images.front().truthIsSim ? std::sqrt(errSum[d] / errCount[d]) : errSum[d] / errCount[d];
    }
    std::vector<double> ratios;
    for (size_t i = 0; i < images.size(); ++i) {
        ratios.push_back(perImage[kOurs][i] / perImage[kClassic][i]);
        state.counters["r:" + images[i].name] = ratios.back();
    }
    state.counters["images"] = static_cast<double>(images.size());
    state.counters["ratio"] = median(perImage[kOurs]) / median(perImage[kClassic]);
    state.counters["ratio_img"] = median(ratios);
    state.counters["ratio_max"] = *std::max_element(ratios.begin(), ratios.end());
}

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
// An iteration of the simulated set costs classic some 15 s (its searches
// on `folds`), one of the photographs about 0.2 s (SB's first 2.5 s).
BENCHMARK(BM_CheckerboardSideBySide)->Arg(0)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_CheckerboardSideBySide)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(15);
BENCHMARK(BM_CheckerboardOurs28x21)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime();
