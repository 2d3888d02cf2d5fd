// The daemon's worker: one thread that does what may take longer than a
// millisecond or two (encoding and decoding files, fsync, syncfs), so the
// event loop never waits on a disk or a codec.
//
// A job runs on the worker thread and returns its completion, which runs
// back on the loop: the worker queues it and writes an eventfd that the
// loop polls (the loop never waits on a condition variable). The queue is
// bounded: post() refuses a job when it is full, and the caller answers
// `busy` or drops the frame. Destroying the Worker runs the jobs already
// queued (a state file or a recording's last frames still reach the disk),
// joins the thread and discards the completions not yet run.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>

#include "daemon/event_loop.hpp"
#include "drivers/unique_fd.hpp"

namespace keystone::daemon {

class Worker {
public:
    // What runs on the loop once the job is done; may be empty.
    using Completion = std::function<void()>;
    // Runs on the worker thread. Must not touch loop-side state: whatever it
    // needs is captured by value. An exception is caught and logged.
    using Job = std::function<Completion()>;

    // Throws std::runtime_error when the eventfd or the thread cannot be
    // made.
    Worker(EventLoop& loop, size_t capacity);
    ~Worker();
    Worker(const Worker&) = delete;
    Worker& operator=(const Worker&) = delete;

    // Queues a job; false (and nothing queued) when `capacity` jobs are
    // already waiting or running. A `reserved` job is queued past the
    // bound: for callers that keep at most one such job of their own in
    // flight (the coalesced state write, a recording's final sync).
    bool post(Job job, bool reserved = false);
    // Jobs queued or running, not counting completions waiting for the loop.
    size_t pending() const;
    size_t capacity() const { return capacity_; }

private:
    void run();
    void onDone();

    EventLoop& loop_;
    const size_t capacity_;
    drivers::UniqueFd eventFd_;
    Source doneSource_;

    mutable std::mutex mutex_;
    std::condition_variable wake_;
    std::deque<Job> jobs_;
    size_t running_ = 0;
    std::deque<Completion> done_;
    bool stopping_ = false;
    std::thread thread_;
};

}  // namespace keystone::daemon
