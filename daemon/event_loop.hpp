// Thin RAII wrappers over sd-event (libsystemd): the daemon's one
// single-threaded loop of fds, timers and signals, and its watchdog.
//
// A Source owns its sd_event_source and the callback behind it; destroying
// the Source removes it from the loop. A Source must not be destroyed from
// inside its own callback (the callback object would die while it runs):
// defer such teardown with a Defer source.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

struct sd_event;
struct sd_event_source;

namespace keystone::daemon {

class Source {
public:
    Source();
    Source(Source&& other) noexcept;
    Source& operator=(Source&& other) noexcept;
    Source(const Source&) = delete;
    Source& operator=(const Source&) = delete;
    ~Source();

    explicit operator bool() const { return source_ != nullptr; }
    // SD_EVENT_ON (1), SD_EVENT_OFF (0) or SD_EVENT_ONESHOT (-1).
    void setEnabled(int mode);
    void enable() { setEnabled(1); }
    void disable() { setEnabled(0); }
    void oneshot() { setEnabled(-1); }
    // Timers: the absolute CLOCK_MONOTONIC time, microseconds.
    void setTime(uint64_t usec);
    // I/O: the EPOLL* events to wait for.
    void setIoEvents(uint32_t events);
    // Of the sources ready at once, the lowest number is dispatched first
    // (sd-event's priorities; 0 is the default).
    void setPriority(int64_t priority);
    void reset();

private:
    friend class EventLoop;
    struct Callback;
    Source(sd_event_source* source, std::unique_ptr<Callback> callback);

    sd_event_source* source_ = nullptr;
    std::unique_ptr<Callback> callback_;
};

class EventLoop {
public:
    // Throws std::runtime_error when sd-event cannot be created.
    EventLoop();
    ~EventLoop();
    EventLoop(const EventLoop&) = delete;
    EventLoop& operator=(const EventLoop&) = delete;

    // Callbacks must not throw past the loop: an exception is caught,
    // logged, and the loop goes on.
    Source addIo(int fd, uint32_t events, std::function<void(uint32_t revents)> callback);
    // A timer on CLOCK_MONOTONIC at `usec` (absolute); fires once unless it
    // is re-armed with setTime() and enable()/oneshot() from its callback.
    Source addTimer(uint64_t usec, std::function<void(uint64_t usec)> callback);
    // The signal is blocked with sigprocmask here first (sd-event reads it
    // through a signalfd, so it must never be delivered the classic way).
    Source addSignal(int signal, std::function<void()> callback);
    // Runs once on the next iteration each time it is made oneshot();
    // created off.
    Source addDefer(std::function<void()> callback);

    // Pings the systemd watchdog from the loop when WatchdogSec= is set;
    // returns whether it is on.
    bool enableWatchdog();
    // Now, CLOCK_MONOTONIC, microseconds.
    uint64_t now() const;
    int run();
    void exit(int code);

private:
    sd_event* event_ = nullptr;
};

// sd_notify(0, ...), ignoring "not under systemd".
void notify(const std::string& state);

}  // namespace keystone::daemon
