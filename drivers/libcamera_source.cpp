#include "drivers/libcamera_source.hpp"

#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/timerfd.h>
#include <sys/mman.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <deque>
#include <libcamera/libcamera.h>
#include <map>
#include <mutex>
#include <optional>
#include <opencv2/imgproc.hpp>

#include "drivers/camera_list.hpp"
#include "drivers/unique_fd.hpp"

// libcamera's API moves between releases; the differences this file meets
// are kept here. Built against Debian 12's 0.0.3; 0.5 replaced AeEnable by
// the exposure and gain modes.
#define KEYSTONE_LIBCAMERA_AT_LEAST(major, minor) \
    (LIBCAMERA_VERSION_MAJOR > (major) ||         \
     (LIBCAMERA_VERSION_MAJOR == (major) && LIBCAMERA_VERSION_MINOR >= (minor)))

namespace keystone::drivers {

namespace lc = libcamera;

namespace {

std::atomic<uint64_t> gOpenings{0};

// No completed request for this long: the camera is taken for gone (the
// first frame of a pipeline that starts slowly included).
constexpr double kStallSeconds = 5.0;

double monotonicSeconds() {
    timespec ts{};
    ::clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

std::vector<lc::PixelFormat> wantedFormats(const std::string& name) {
    if (name == "nv12") return {lc::formats::NV12};
    if (name == "yuv420") return {lc::formats::YUV420};
    if (name == "yuyv") return {lc::formats::YUYV};
    // The YUV formats first (the tracker reads luma), then what simple
    // pipelines such as vimc's give.
    return {lc::formats::NV12, lc::formats::YUV420, lc::formats::YUYV, lc::formats::RGB888,
            lc::formats::BGR888, lc::formats::R8};
}

bool supported(const lc::PixelFormat& f) {
    for (const auto& w : wantedFormats("auto"))
        if (w == f) return true;
    return false;
}

// One mapping per dma-buf behind a FrameBuffer's planes, plane pointers
// into it.
struct MappedBuffer {
    std::vector<std::pair<void*, size_t>> maps;
    std::vector<const uint8_t*> planes;
    ~MappedBuffer() {
        for (auto& [p, n] : maps) ::munmap(p, n);
    }
};

}  // namespace

struct LibcameraSource::State {
    std::string id;
    std::unique_ptr<lc::CameraManager> manager;
    std::shared_ptr<lc::Camera> camera;
    bool acquired = false;
    bool started = false;
    std::unique_ptr<lc::CameraConfiguration> config;
    lc::Stream* stream = nullptr;
    std::unique_ptr<lc::FrameBufferAllocator> allocator;
    std::vector<std::unique_ptr<lc::Request>> requests;
    std::map<const lc::FrameBuffer*, std::unique_ptr<MappedBuffer>> mapped;
    UniqueFd wake;   // eventfd: written on libcamera's thread, read on the loop
    UniqueFd tick;   // timerfd, once a second: a camera that stops delivering
    UniqueFd poll;   // epoll over both: the one fd the loop watches
    double lastDelivery = 0;  // CLOCK_MONOTONIC seconds of the last completed request

    // Shared with libcamera's thread.
    std::mutex mutex;
    std::deque<lc::Request*> completed;
    std::atomic<bool> removed{false};
    bool lost = false;  // the loop took the camera for gone (stalled, ENODEV)

    // The loop's own.
    uint64_t generation = 0;
    uint64_t sequence = 0;
    uint64_t dropped = 0;
    uint64_t skipped = 0;
    int width = 0, height = 0;
    unsigned stride = 0;
    double requestedRate = 0;
    double frameRate = 0;
    CameraControls wanted;
    double firstFrame = -1;
    bool locked = false;
    lc::ControlList pending;  // controls for the next request queued
    nlohmann::json set = nlohmann::json::object();
    nlohmann::json exposure;
    std::vector<std::string> problems;
    std::optional<int32_t> lastExposureUs;
    std::optional<float> lastGain;
    std::optional<std::array<float, 2>> lastColourGains;

    void onCompleted(lc::Request* r) {
        {
            std::lock_guard<std::mutex> lock(mutex);
            completed.push_back(r);
        }
        poke();
    }
    void onRemoved(std::shared_ptr<lc::Camera> c) {
        if (c != camera) return;
        removed = true;
        poke();
    }
    void poke() {
        const uint64_t one = 1;
        // The loop reads the count; a full counter (never) only loses a wake-up.
        [[maybe_unused]] const ssize_t n = ::write(wake.get(), &one, sizeof one);
    }

    bool has(const lc::ControlId& control) const { return camera->controls().count(&control) != 0; }
    void applyConfigured(double framePeriod);
    void lock(double framePeriod);
    void setExposure(double seconds, double framePeriod);
    void convert(const lc::FrameBuffer& buffer, cv::Mat* out);
    void stop();
};

void LibcameraSource::State::setExposure(double seconds, double framePeriod) {
    const lc::ControlInfo& info = camera->controls().at(&lc::controls::ExposureTime);
    const int64_t lo = std::max<int64_t>(1, info.min().get<int32_t>());
    const int64_t hi = std::max<int64_t>(lo, info.max().get<int32_t>());
    const ExposureChoice e = exposureForProjector(seconds, wanted.projectorRefreshHz, framePeriod, 1e-6, lo, hi, 1);
    pending.set(lc::controls::ExposureTime, static_cast<int32_t>(e.units));
    set["ExposureTime"] = e.units;
    exposure = {{"seconds", e.seconds}, {"projector_periods", e.periods}};
    if (wanted.projectorRefreshHz > 0) exposure["projector_refresh_hz"] = wanted.projectorRefreshHz;
}

// The configuration names controls as v4l2-ctl does; these are the ones
// with a libcamera equivalent.
void LibcameraSource::State::applyConfigured(double framePeriod) {
    for (const auto& [key, value] : wanted.byName) {
        if (key == "auto_exposure" && has(lc::controls::AeEnable)) {
            // The V4L2 menu: 1 is manual, the others automatic.
            pending.set(lc::controls::AeEnable, value != 1);
            set["AeEnable"] = value != 1;
        } else if (key == "exposure_time_absolute" && has(lc::controls::ExposureTime)) {
            setExposure(static_cast<double>(value) * 100e-6, framePeriod);
        } else if (key == "gain" && has(lc::controls::AnalogueGain)) {
            // V4L2 gains have no unit; here the value is hundredths of the
            // analogue gain (100: x1).
            pending.set(lc::controls::AnalogueGain, static_cast<float>(value) / 100.0f);
            set["AnalogueGain"] = static_cast<double>(value) / 100.0;
        } else if (key == "white_balance_automatic" && has(lc::controls::AwbEnable)) {
            pending.set(lc::controls::AwbEnable, value != 0);
            set["AwbEnable"] = value != 0;
        } else {
            problems.push_back(key + ": " + id + " has no such control");
        }
    }
    // One frame duration, min = max: the rate does not drift with exposure.
    if (requestedRate > 0 && has(lc::controls::FrameDurationLimits)) {
        const auto us = static_cast<int64_t>(std::llround(1e6 / requestedRate));
        const std::array<int64_t, 2> limits{us, us};
        pending.set(lc::controls::FrameDurationLimits, lc::Span<const int64_t, 2>(limits));
        set["FrameDurationLimits"] = {us, us};
    }
}

void LibcameraSource::State::lock(double framePeriod) {
    locked = true;
    const bool configuredExposure = set.contains("ExposureTime");
#if KEYSTONE_LIBCAMERA_AT_LEAST(0, 5)
    if (has(lc::controls::ExposureTimeMode)) {
        pending.set(lc::controls::ExposureTimeMode, lc::controls::ExposureTimeModeManual);
        set["ExposureTimeMode"] = "manual";
    }
    if (has(lc::controls::AnalogueGainMode)) {
        pending.set(lc::controls::AnalogueGainMode, lc::controls::AnalogueGainModeManual);
        set["AnalogueGainMode"] = "manual";
    }
#else
    if (has(lc::controls::AeEnable)) {
        pending.set(lc::controls::AeEnable, false);
        set["AeEnable"] = false;
    }
#endif
    if (has(lc::controls::ExposureTime) && !configuredExposure && lastExposureUs)
        setExposure(static_cast<double>(*lastExposureUs) * 1e-6, framePeriod);
    if (has(lc::controls::AnalogueGain) && lastGain) {
        pending.set(lc::controls::AnalogueGain, *lastGain);
        set["AnalogueGain"] = *lastGain;
    }
    if (has(lc::controls::AwbEnable)) {
        pending.set(lc::controls::AwbEnable, false);
        set["AwbEnable"] = false;
    }
    if (has(lc::controls::ColourGains) && lastColourGains) {
        pending.set(lc::controls::ColourGains, lc::Span<const float, 2>(*lastColourGains));
        set["ColourGains"] = {(*lastColourGains)[0], (*lastColourGains)[1]};
    }
    if (!has(lc::controls::ExposureTime) && !has(lc::controls::AeEnable) && !has(lc::controls::AwbEnable))
        problems.push_back(id + " has no exposure or white balance controls to lock");
}

void LibcameraSource::State::convert(const lc::FrameBuffer& buffer, cv::Mat* out) {
    const MappedBuffer& m = *mapped.at(&buffer);
    const lc::PixelFormat f = config->at(0).pixelFormat;
    auto* p0 = const_cast<uint8_t*>(m.planes[0]);
    const size_t s = stride;
    if (f == lc::formats::NV12) {
        auto* uv = const_cast<uint8_t*>(m.planes.size() > 1 ? m.planes[1] : m.planes[0] + s * height);
        cv::cvtColorTwoPlane(cv::Mat(height, width, CV_8UC1, p0, s), cv::Mat(height / 2, width / 2, CV_8UC2, uv, s),
                             *out, cv::COLOR_YUV2BGR_NV12);
    } else if (f == lc::formats::YUV420) {
        // I420 as OpenCV reads it: the three planes packed, no padding.
        const uint8_t* u = m.planes.size() > 1 ? m.planes[1] : m.planes[0] + s * height;
        const uint8_t* v = m.planes.size() > 2 ? m.planes[2] : u + (s / 2) * (height / 2);
        cv::Mat i420(height * 3 / 2, width, CV_8UC1);
        for (int y = 0; y < height; ++y) std::memcpy(i420.ptr(y), p0 + s * y, static_cast<size_t>(width));
        auto* chroma = i420.ptr(height);
        const size_t cw = static_cast<size_t>(width / 2);
        for (int y = 0; y < height / 2; ++y) std::memcpy(chroma + cw * y, u + (s / 2) * y, cw);
        chroma += cw * static_cast<size_t>(height / 2);
        for (int y = 0; y < height / 2; ++y) std::memcpy(chroma + cw * y, v + (s / 2) * y, cw);
        cv::cvtColor(i420, *out, cv::COLOR_YUV2BGR_I420);
    } else if (f == lc::formats::YUYV) {
        cv::cvtColor(cv::Mat(height, width, CV_8UC2, p0, s), *out, cv::COLOR_YUV2BGR_YUYV);
    } else if (f == lc::formats::RGB888) {
        // DRM's RGB888 is B, G, R in memory: OpenCV's order.
        cv::Mat(height, width, CV_8UC3, p0, s).copyTo(*out);
    } else if (f == lc::formats::BGR888) {
        cv::cvtColor(cv::Mat(height, width, CV_8UC3, p0, s), *out, cv::COLOR_RGB2BGR);
    } else {
        cv::cvtColor(cv::Mat(height, width, CV_8UC1, p0, s), *out, cv::COLOR_GRAY2BGR);
    }
}

void LibcameraSource::State::stop() {
    // A camera whose device is gone is not stopped: libcamera 0.0.3 cannot
    // get its queued buffers back from a removed device and aborts the
    // process in PipelineHandler::stop(). It is abandoned instead; once the
    // manager's thread has ended, nothing refers to our requests any more
    // and they go with the rest.
    const bool gone = removed || lost;
    if (started && !gone) camera->stop();
    started = false;
    if (camera) camera->requestCompleted.disconnect();
    if (manager) manager->cameraRemoved.disconnect();
    if (gone && manager) manager->stop();
    {
        std::lock_guard<std::mutex> lock(mutex);
        completed.clear();
    }
    requests.clear();
    mapped.clear();
    if (allocator && stream && !gone) allocator->free(stream);
    allocator.reset();
    config.reset();
    if (acquired && !gone) camera->release();
    acquired = false;
    camera.reset();
    if (manager && !gone) manager->stop();
    manager.reset();
}

LibcameraSource::LibcameraSource(const LibcameraOptions& options) : s_(std::make_unique<State>()) {
    State& s = *s_;
    s.generation = ++gOpenings;
    s.wanted = options.controls;
    s.requestedRate = options.frameRate;
    s.wake.reset(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
    if (!s.wake) throw std::runtime_error(std::string("Failed to create an eventfd: ") + std::strerror(errno));
    // libcamera reports a removed camera through udev; a camera whose
    // stream stops without that word (a wedged driver, an unplug udev did
    // not see) is noticed by the clock: no request for kStallSeconds.
    s.tick.reset(::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC));
    s.poll.reset(::epoll_create1(EPOLL_CLOEXEC));
    if (!s.tick || !s.poll) throw std::runtime_error(std::string("Failed to create a timer: ") + std::strerror(errno));
    const itimerspec second{{1, 0}, {1, 0}};
    ::timerfd_settime(s.tick.get(), 0, &second, nullptr);
    for (const int fd : {s.wake.get(), s.tick.get()}) {
        epoll_event ev{};
        ev.events = EPOLLIN;
        ev.data.fd = fd;
        if (::epoll_ctl(s.poll.get(), EPOLL_CTL_ADD, fd, &ev) < 0)
            throw std::runtime_error(std::string("Failed to watch the camera's fds: ") + std::strerror(errno));
    }
    s.lastDelivery = monotonicSeconds();
    s.manager = std::make_unique<lc::CameraManager>();
    if (const int r = s.manager->start(); r < 0)
        throw std::runtime_error(std::string("Failed to start libcamera's camera manager: ") + std::strerror(-r));
    try {
        const auto cameras = s.manager->cameras();
        if (options.id.empty()) {
            if (cameras.empty()) throw DeviceLost("libcamera: no camera found");
            s.camera = cameras.front();
        } else {
            s.camera = s.manager->get(options.id);
            if (!s.camera) throw DeviceLost("libcamera: no camera \"" + options.id + "\"");
        }
        s.id = s.camera->id();
        s.manager->cameraRemoved.connect(&s, &State::onRemoved);
        if (const int r = s.camera->acquire(); r < 0)
            throw std::runtime_error("Failed to acquire camera " + s.id + ": " + std::strerror(-r));
        s.acquired = true;

        const std::vector<lc::StreamRole> roles{lc::StreamRole::Viewfinder};
        s.config = s.camera->generateConfiguration(roles);
        if (!s.config || s.config->empty()) throw std::runtime_error("camera " + s.id + " offers no stream");
        lc::StreamConfiguration& sc = s.config->at(0);
        bool found = false;
        for (const auto& f : wantedFormats(options.pixelFormat)) {
            sc.pixelFormat = f;
            sc.size = {static_cast<unsigned>(options.width), static_cast<unsigned>(options.height)};
            sc.bufferCount = static_cast<unsigned>(std::max(2, options.buffers));
            if (s.config->validate() != lc::CameraConfiguration::Invalid && sc.pixelFormat == f) {
                found = true;
                break;
            }
        }
        if (!found || !supported(sc.pixelFormat))
            throw std::runtime_error("camera " + s.id + " offers no format the tracker reads (pixel_format " +
                                     options.pixelFormat + ")");
        if (const int r = s.camera->configure(s.config.get()); r < 0)
            throw std::runtime_error("Failed to configure camera " + s.id + ": " + std::strerror(-r));
        s.stream = sc.stream();
        s.width = static_cast<int>(sc.size.width);
        s.height = static_cast<int>(sc.size.height);
        s.stride = sc.stride;

        s.allocator = std::make_unique<lc::FrameBufferAllocator>(s.camera);
        if (const int r = s.allocator->allocate(s.stream); r < 0)
            throw std::runtime_error("Failed to allocate buffers for camera " + s.id + ": " + std::strerror(-r));
        for (const auto& buffer : s.allocator->buffers(s.stream)) {
            auto m = std::make_unique<MappedBuffer>();
            std::map<int, std::pair<const uint8_t*, size_t>> byFd;
            for (const auto& plane : buffer->planes()) {
                const int fd = plane.fd.get();
                size_t end = static_cast<size_t>(plane.offset) + plane.length;
                auto it = byFd.find(fd);
                if (it == byFd.end() || it->second.second < end) {
                    // Map each dma-buf once, as far as its last plane.
                    for (const auto& other : buffer->planes())
                        if (other.fd.get() == fd) end = std::max(end, static_cast<size_t>(other.offset) + other.length);
                    void* p = ::mmap(nullptr, end, PROT_READ, MAP_SHARED, fd, 0);
                    if (p == MAP_FAILED)
                        throw std::runtime_error("Failed to map a buffer of camera " + s.id + ": " + std::strerror(errno));
                    m->maps.emplace_back(p, end);
                    byFd[fd] = {static_cast<const uint8_t*>(p), end};
                }
            }
            for (const auto& plane : buffer->planes()) m->planes.push_back(byFd.at(plane.fd.get()).first + plane.offset);
            std::unique_ptr<lc::Request> request = s.camera->createRequest();
            if (!request || request->addBuffer(s.stream, buffer.get()) < 0)
                throw std::runtime_error("Failed to make a request for camera " + s.id);
            s.mapped[buffer.get()] = std::move(m);
            s.requests.push_back(std::move(request));
        }

        s.pending = lc::ControlList(s.camera->controls());
        s.applyConfigured(options.frameRate > 0 ? 1.0 / options.frameRate : 0);
        s.camera->requestCompleted.connect(&s, &State::onCompleted);
        if (const int r = s.camera->start(&s.pending); r < 0)
            throw std::runtime_error("Failed to start camera " + s.id + ": " + std::strerror(-r));
        s.started = true;
        s.pending.clear();
        for (auto& request : s.requests)
            if (const int r = s.camera->queueRequest(request.get()); r < 0)
                throw std::runtime_error("Failed to queue a request on camera " + s.id + ": " + std::strerror(-r));
    } catch (...) {
        s.stop();
        throw;
    }
}

LibcameraSource::~LibcameraSource() { s_->stop(); }

std::string LibcameraSource::describe() const {
    return "libcamera " + s_->id + " " + std::to_string(s_->width) + "x" + std::to_string(s_->height) + " " +
           (s_->config ? s_->config->at(0).pixelFormat.toString() : std::string("?"));
}

int LibcameraSource::pollFd() const { return s_->poll.get(); }
uint64_t LibcameraSource::generation() const { return s_->generation; }
double LibcameraSource::frameRate() const { return s_->frameRate; }
int LibcameraSource::width() const { return s_->width; }
int LibcameraSource::height() const { return s_->height; }

nlohmann::json LibcameraSource::report() const {
    const State& s = *s_;
    nlohmann::json j = {{"controls", s.set},          {"locked", s.locked},
                        {"settle_s", s.wanted.settleSeconds}, {"format", s.config->at(0).pixelFormat.toString()},
                        {"frame_rate", s.frameRate},  {"timestamps", "driver"},
                        {"skipped_buffers", s.skipped}, {"generation", s.generation},
                        {"libcamera", LIBCAMERA_VERSION_MAJOR == 0 && LIBCAMERA_VERSION_MINOR == 0
                                          ? std::string("0.0.") + std::to_string(LIBCAMERA_VERSION_PATCH)
                                          : std::to_string(LIBCAMERA_VERSION_MAJOR) + "." +
                                                std::to_string(LIBCAMERA_VERSION_MINOR)}};
    if (!s.exposure.is_null()) j["exposure"] = s.exposure;
    if (!s.problems.empty()) j["problems"] = s.problems;
    return j;
}

bool LibcameraSource::next(Frame* frame) {
    State& s = *s_;
    frame->image.release();
    uint64_t count = 0;
    [[maybe_unused]] ssize_t n = ::read(s.wake.get(), &count, sizeof count);
    n = ::read(s.tick.get(), &count, sizeof count);
    if (s.removed) throw DeviceLost("libcamera: camera " + s.id + " was removed");
    std::deque<lc::Request*> done;
    {
        std::lock_guard<std::mutex> lock(s.mutex);
        done.swap(s.completed);
    }
    const double now = monotonicSeconds();
    if (!done.empty()) {
        s.lastDelivery = now;
    } else if (now - s.lastDelivery > kStallSeconds) {
        s.lost = true;
        throw DeviceLost("libcamera: camera " + s.id + " delivered nothing for " +
                         std::to_string(static_cast<int>(kStallSeconds)) + " s");
    }
    lc::Request* newest = nullptr;
    for (lc::Request* r : done) {
        if (r->status() == lc::Request::RequestCancelled) continue;
        if (newest) ++s.dropped;
        newest = r;
    }
    bool converted = false;
    if (newest) {
        const lc::FrameBuffer* buffer = newest->buffers().begin()->second;
        const lc::FrameMetadata& md = buffer->metadata();
        const lc::ControlList& meta = newest->metadata();
        if (const auto e = meta.get(lc::controls::ExposureTime)) s.lastExposureUs = *e;
        if (const auto g = meta.get(lc::controls::AnalogueGain)) s.lastGain = *g;
        if (const auto c = meta.get(lc::controls::ColourGains)) s.lastColourGains = std::array<float, 2>{(*c)[0], (*c)[1]};
        if (const auto d = meta.get(lc::controls::FrameDuration); d && *d > 0) s.frameRate = 1e6 / static_cast<double>(*d);
        else if (s.requestedRate > 0 && s.set.contains("FrameDurationLimits")) s.frameRate = s.requestedRate;
        if (md.status == lc::FrameMetadata::FrameSuccess) {
            s.convert(*buffer, &frame->image);
            converted = !frame->image.empty();
            // The sensor's start-of-exposure time where the pipeline gives
            // it, else the buffer's: both CLOCK_MONOTONIC nanoseconds.
            const auto sensor = meta.get(lc::controls::SensorTimestamp);
            const uint64_t ns = sensor ? static_cast<uint64_t>(*sensor) : md.timestamp;
            frame->timestamp = static_cast<double>(ns) * 1e-9;
        }
    }
    // Every request goes back, the newest last, with what is to change.
    for (lc::Request* r : done) {
        if (r->status() == lc::Request::RequestCancelled) continue;
        r->reuse(lc::Request::ReuseBuffers);
        if (r == newest && !s.pending.empty()) {
            r->controls().merge(s.pending);
            s.pending.clear();
        }
        if (const int e = s.camera->queueRequest(r); e < 0) {
            if (e == -ENODEV) {
                s.lost = true;
                throw DeviceLost("libcamera: camera " + s.id + " went away");
            }
            throw std::runtime_error("Failed to queue a request on camera " + s.id + ": " + std::strerror(-e));
        }
    }
    if (newest && !converted) ++s.skipped;
    if (!converted) return true;
    frame->sequence = s.sequence++;
    if (!s.locked && s.wanted.settleSeconds > 0) {
        if (s.firstFrame < 0) s.firstFrame = frame->timestamp;
        if (frame->timestamp - s.firstFrame >= s.wanted.settleSeconds)
            s.lock(s.frameRate > 0 ? 1.0 / s.frameRate : (s.requestedRate > 0 ? 1.0 / s.requestedRate : 0));
    }
    return true;
}

std::vector<CameraInfo> listLibcameraCameras(std::string* problem) {
    std::vector<CameraInfo> out;
    lc::CameraManager manager;
    if (const int r = manager.start(); r < 0) {
        *problem = std::string("Failed to start libcamera's camera manager: ") + std::strerror(-r);
        return out;
    }
    for (const auto& camera : manager.cameras()) {
        CameraInfo info;
        info.kind = "libcamera";
        info.id = camera->id();
        const lc::ControlList& props = camera->properties();
        if (const auto model = props.get(lc::properties::Model)) info.driver = *model;
        const std::vector<lc::StreamRole> roles{lc::StreamRole::Viewfinder};
        if (camera->acquire() == 0) {
            if (auto config = camera->generateConfiguration(roles); config && !config->empty()) {
                const lc::StreamFormats& formats = config->at(0).formats();
                for (const auto& f : formats.pixelformats()) {
                    CameraFormat cf{f.toString(), {}};
                    const lc::SizeRange range = formats.range(f);
                    cf.sizes.push_back(range.min.toString() + "-" + range.max.toString());
                    cf.name += supported(f) ? "" : " (not read)";
                    info.formats.push_back(cf);
                }
            }
            camera->release();
        } else {
            info.usable = false;
            info.note = "in use";
        }
        out.push_back(info);
    }
    manager.stop();
    return out;
}

}  // namespace keystone::drivers
