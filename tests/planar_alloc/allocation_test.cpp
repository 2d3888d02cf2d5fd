// Heap allocations of a tracking frame, counted: this test program replaces
// the global operator new and, on glibc, interposes malloc and its kin (Eigen
// and OpenCV allocate through those, not through operator new), so every
// allocation made while counting is seen. A tracking frame must make none.
#include <gtest/gtest.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <new>
#include <tuple>
#include <opencv2/core/utility.hpp>
#include <vector>

#include "sim/evaluation.hpp"
#include "sim/scenario.hpp"
#include "vision/planar/tracker.hpp"

#if defined(__SANITIZE_ADDRESS__)
#define KEYSTONE_COUNT_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define KEYSTONE_COUNT_MALLOC 0
#endif
#endif
#if !defined(KEYSTONE_COUNT_MALLOC) && defined(__GLIBC__)
#define KEYSTONE_COUNT_MALLOC 1
#endif
#ifndef KEYSTONE_COUNT_MALLOC
#define KEYSTONE_COUNT_MALLOC 0
#endif

namespace {

std::atomic<bool> counting{false};
std::atomic<long> allocations{0};

long trapAt = -1;  // KEYSTONE_ALLOC_TRAP=N: stop at the N-th counted allocation (under a debugger)

void count() {
    if (!counting.load(std::memory_order_relaxed)) return;
    if (allocations.fetch_add(1, std::memory_order_relaxed) == trapAt) __builtin_trap();
}

}  // namespace

#if KEYSTONE_COUNT_MALLOC
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);

void* malloc(size_t n) {
    count();
    return __libc_malloc(n);
}
void* calloc(size_t n, size_t size) {
    count();
    return __libc_calloc(n, size);
}
void* realloc(void* p, size_t n) {
    count();
    return __libc_realloc(p, n);
}
void* memalign(size_t alignment, size_t n) {
    count();
    return __libc_memalign(alignment, n);
}
void* aligned_alloc(size_t alignment, size_t n) {
    count();
    return __libc_memalign(alignment, n);
}
int posix_memalign(void** out, size_t alignment, size_t n) {
    count();
    void* p = __libc_memalign(alignment, n);
    if (!p) return ENOMEM;
    *out = p;
    return 0;
}
}
#endif

void* operator new(size_t n) {
    count();
    if (void* p = std::malloc(n ? n : 1)) return p;
    throw std::bad_alloc();
}
void* operator new[](size_t n) {
    count();
    if (void* p = std::malloc(n ? n : 1)) return p;
    throw std::bad_alloc();
}
// operator new above takes its memory from malloc, so free returns it
// (which GCC cannot see once both are inlined).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpragmas"
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace kv = keystone::vision;
namespace ks = keystone::sim;

namespace {

struct Counted {
    long allocations = 0;
    int tracked = 0;
};

// 100 tracking frames after the lock, frames rendered beforehand.
Counted countTracking(int width, int greenFramePx, kv::FilterScalar scalar) {
    cv::setNumThreads(1);
    ks::ScenarioOptions o;
    o.cameraWidth = width;
    o.cameraHeight = width * 3 / 4;
    o.frames = 20;
    o.seed = 3;
    ks::Scenario scene = ks::makeScenario("handheld", o);
    scene.greenFramePx = greenFramePx;
    std::vector<cv::Mat> frames;
    for (int i = 0; i < scene.frameCount(); ++i) frames.push_back(scene.renderFrame(i));
    kv::TrackerConfig cfg = ks::trackerConfigFor(scene);
    cfg.scalar = scalar;
    kv::PlanarTracker tracker(scene.rig.pair(), cfg);
    // Lock, and let every buffer reach its size.
    for (int i = 0; i < 10; ++i) tracker.process(frames[static_cast<size_t>(i)], i / 30.0);
    Counted c;
    if (const char* trap = std::getenv("KEYSTONE_ALLOC_TRAP")) trapAt = std::atol(trap);
    allocations = 0;
    counting = true;
    for (int k = 0; k < 100; ++k) {
        const int i = 10 + k % 10;
        const kv::TrackResult r = tracker.process(frames[static_cast<size_t>(i)], (10 + k) / 30.0);
        c.tracked += r.state == kv::TrackState::Tracking;
    }
    counting = false;
    c.allocations = allocations;
    return c;
}

}  // namespace

TEST(TrackingAllocations, NoneOverAHundredFrames) {
    if (!KEYSTONE_COUNT_MALLOC) GTEST_SKIP() << "malloc is not interposed in this build (sanitizer or not glibc)";
    for (const auto& [width, gf, scalar] : {std::tuple{640, 12, kv::FilterScalar::Float},
                                            std::tuple{640, 8, kv::FilterScalar::Float},
                                            std::tuple{320, 12, kv::FilterScalar::Fixed}}) {
        const Counted c = countTracking(width, gf, scalar);
        EXPECT_EQ(c.tracked, 100) << width << " green " << gf;
        EXPECT_EQ(c.allocations, 0) << width << " green " << gf;
    }
}

// The counter sees what it must: a frame with a fresh tracker allocates.
TEST(TrackingAllocations, TheCounterCountsMallocAndNew) {
    if (!KEYSTONE_COUNT_MALLOC) GTEST_SKIP() << "malloc is not interposed in this build (sanitizer or not glibc)";
    allocations = 0;
    counting = true;
    auto* v = new std::vector<int>(100);
    void* p = std::malloc(64);
    cv::Mat m(10, 10, CV_8UC1);
    counting = false;
    std::free(p);
    delete v;
    EXPECT_GE(allocations.load(), 4);
}
