#include "daemon/event_loop.hpp"

#include <signal.h>
#include <systemd/sd-daemon.h>
#include <systemd/sd-event.h>
#include <time.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>
#include <stdexcept>
#include <utility>

namespace keystone::daemon {

namespace {

[[noreturn]] void fail(const char* what, int r) {
    throw std::runtime_error(std::string("Failed to ") + what + ": " + std::strerror(-r));
}

// Runs a callback so that an exception cannot unwind into C code.
template <typename F>
int guarded(const char* what, F&& f) {
    try {
        f();
    } catch (const std::exception& e) {
        std::fprintf(stderr, "keystoned: %s: %s\n", what, e.what());
    }
    return 0;
}

}  // namespace

struct Source::Callback {
    std::function<void(uint32_t)> io;
    std::function<void(uint64_t)> timer;
    std::function<void()> plain;
};

Source::Source() = default;

Source::Source(sd_event_source* source, std::unique_ptr<Callback> callback)
    : source_(source), callback_(std::move(callback)) {}

Source::Source(Source&& other) noexcept
    : source_(std::exchange(other.source_, nullptr)), callback_(std::move(other.callback_)) {}

Source& Source::operator=(Source&& other) noexcept {
    if (this != &other) {
        reset();
        source_ = std::exchange(other.source_, nullptr);
        callback_ = std::move(other.callback_);
    }
    return *this;
}

Source::~Source() { reset(); }

void Source::reset() {
    // Disable before unref: the loop may hold a reference of its own while
    // it dispatches, and the callback object dies right after this.
    if (source_) {
        sd_event_source_set_enabled(source_, SD_EVENT_OFF);
        sd_event_source_unref(source_);
        source_ = nullptr;
    }
    callback_.reset();
}

void Source::setEnabled(int mode) {
    if (source_) sd_event_source_set_enabled(source_, mode);
}

void Source::setTime(uint64_t usec) {
    if (source_) sd_event_source_set_time(source_, usec);
}

void Source::setIoEvents(uint32_t events) {
    if (source_) sd_event_source_set_io_events(source_, events);
}

void Source::setPriority(int64_t priority) {
    if (source_) sd_event_source_set_priority(source_, priority);
}

EventLoop::EventLoop() {
    const int r = sd_event_new(&event_);
    if (r < 0) fail("create the event loop", r);
}

EventLoop::~EventLoop() { sd_event_unref(event_); }

Source EventLoop::addIo(int fd, uint32_t events, std::function<void(uint32_t)> callback) {
    auto cb = std::make_unique<Source::Callback>();
    cb->io = std::move(callback);
    sd_event_source* s = nullptr;
    const int r = sd_event_add_io(
        event_, &s, fd, events,
        [](sd_event_source*, int, uint32_t revents, void* user) {
            return guarded("I/O handler", [&] { static_cast<Source::Callback*>(user)->io(revents); });
        },
        cb.get());
    if (r < 0) fail("watch a file descriptor", r);
    return Source(s, std::move(cb));
}

Source EventLoop::addTimer(uint64_t usec, std::function<void(uint64_t)> callback) {
    auto cb = std::make_unique<Source::Callback>();
    cb->timer = std::move(callback);
    sd_event_source* s = nullptr;
    // 1 ms accuracy: frame pacing wants the tick close to its deadline, and
    // anything finer only costs wake-ups.
    const int r = sd_event_add_time(
        event_, &s, CLOCK_MONOTONIC, usec, 1000,
        [](sd_event_source*, uint64_t now, void* user) {
            return guarded("timer", [&] { static_cast<Source::Callback*>(user)->timer(now); });
        },
        cb.get());
    if (r < 0) fail("add a timer", r);
    return Source(s, std::move(cb));
}

Source EventLoop::addSignal(int signal, std::function<void()> callback) {
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, signal);
    if (sigprocmask(SIG_BLOCK, &set, nullptr) != 0) fail("block a signal", -errno);
    auto cb = std::make_unique<Source::Callback>();
    cb->plain = std::move(callback);
    sd_event_source* s = nullptr;
    const int r = sd_event_add_signal(
        event_, &s, signal,
        [](sd_event_source*, const struct signalfd_siginfo*, void* user) {
            return guarded("signal handler", [&] { static_cast<Source::Callback*>(user)->plain(); });
        },
        cb.get());
    if (r < 0) fail("watch a signal", r);
    return Source(s, std::move(cb));
}

Source EventLoop::addDefer(std::function<void()> callback) {
    auto cb = std::make_unique<Source::Callback>();
    cb->plain = std::move(callback);
    sd_event_source* s = nullptr;
    const int r = sd_event_add_defer(
        event_, &s,
        [](sd_event_source*, void* user) {
            return guarded("deferred work", [&] { static_cast<Source::Callback*>(user)->plain(); });
        },
        cb.get());
    if (r < 0) fail("add a deferred event", r);
    sd_event_source_set_enabled(s, SD_EVENT_OFF);
    return Source(s, std::move(cb));
}

bool EventLoop::enableWatchdog() { return sd_event_set_watchdog(event_, 1) > 0; }

uint64_t EventLoop::now() const {
    // The clock itself rather than sd_event_now(): after a long frame the
    // loop's cached time of this iteration is stale, and pacing needs now.
    struct timespec ts {};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<uint64_t>(ts.tv_sec) * 1000000u + static_cast<uint64_t>(ts.tv_nsec) / 1000u;
}

int EventLoop::run() {
    const int r = sd_event_loop(event_);
    if (r < 0) fail("run the event loop", r);
    return r;
}

void EventLoop::exit(int code) { sd_event_exit(event_, code); }

void notify(const std::string& state) { sd_notify(0, state.c_str()); }

}  // namespace keystone::daemon
