#include "daemon/worker.hpp"

#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <stdexcept>
#include <utility>

namespace keystone::daemon {

Worker::Worker(EventLoop& loop, size_t capacity) : loop_(loop), capacity_(capacity == 0 ? 1 : capacity) {
    eventFd_.reset(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
    if (!eventFd_) throw std::runtime_error(std::string("Failed to create the worker's eventfd: ") + std::strerror(errno));
    doneSource_ = loop_.addIo(eventFd_.get(), EPOLLIN, [this](uint32_t) { onDone(); });
    thread_ = std::thread([this] { run(); });
}

Worker::~Worker() {
    {
        std::lock_guard lock(mutex_);
        stopping_ = true;
    }
    wake_.notify_one();
    thread_.join();
    doneSource_.reset();
}

bool Worker::post(Job job, bool reserved) {
    {
        std::lock_guard lock(mutex_);
        if (stopping_ || (!reserved && jobs_.size() + running_ >= capacity_)) return false;
        jobs_.push_back(std::move(job));
    }
    wake_.notify_one();
    return true;
}

size_t Worker::pending() const {
    std::lock_guard lock(mutex_);
    return jobs_.size() + running_;
}

void Worker::run() {
    // Below the loop: on a board with few cores the tracker's frame comes
    // before a file being encoded (a recording drops frames instead).
    ::setpriority(PRIO_PROCESS, static_cast<id_t>(::syscall(SYS_gettid)), 10);
    std::unique_lock lock(mutex_);
    for (;;) {
        wake_.wait(lock, [this] { return stopping_ || !jobs_.empty(); });
        // Queued jobs are finished even when stopping: they are writes the
        // daemon has promised (state, recorded frames).
        if (jobs_.empty()) return;
        Job job = std::move(jobs_.front());
        jobs_.pop_front();
        ++running_;
        lock.unlock();
        Completion completion;
        try {
            completion = job();
        } catch (const std::exception& e) {
            std::fprintf(stderr, "keystoned: worker: %s\n", e.what());
        }
        job = nullptr;  // what it captured goes here, off the loop
        lock.lock();
        --running_;
        if (completion && !stopping_) {
            done_.push_back(std::move(completion));
            const uint64_t one = 1;
            [[maybe_unused]] const ssize_t n = ::write(eventFd_.get(), &one, sizeof one);
        }
    }
}

void Worker::onDone() {
    uint64_t count = 0;
    [[maybe_unused]] const ssize_t n = ::read(eventFd_.get(), &count, sizeof count);
    std::deque<Completion> done;
    {
        std::lock_guard lock(mutex_);
        done.swap(done_);
    }
    for (auto& c : done) {
        try {
            c();
        } catch (const std::exception& e) {
            std::fprintf(stderr, "keystoned: worker completion: %s\n", e.what());
        }
    }
}

}  // namespace keystone::daemon
