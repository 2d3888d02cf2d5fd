#include "drivers/kms_display.hpp"

#include <drm_fourcc.h>
#include <gbm.h>
#include <poll.h>
#include <xf86drm.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>

namespace keystone::drivers::kms {

namespace {

constexpr uint64_t kMaxBackoffMs = 8000;

uint64_t monotonicUsec() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<uint64_t>(ts.tv_sec) * 1000000u + static_cast<uint64_t>(ts.tv_nsec) / 1000u;
}

std::string errnoText(int err) {
    std::string s = std::strerror(err);
    if (err == EACCES || err == EPERM) s += " (another program is DRM master?)";
    return s;
}

// 0 while the device is ours to commit to, else why not: EACCES when
// another program is DRM master, ENODEV when the device has gone. The
// kernel answers AUTH_MAGIC to the master only (EACCES to anyone else), and
// to the master with EINVAL for magic 0, which it never hands out; a device
// that has gone answers ENODEV to every ioctl. libdrm's drmIsMaster() is the
// same call without telling the last two apart.
int ownership(int fd) {
    const int r = drmAuthMagic(fd, 0);
    return r == -EACCES || r == -EPERM || r == -ENODEV ? -r : 0;
}

// The framebuffer of a bo, in its user data: removed when the bo is
// destroyed (with its surface), not per frame.
struct Framebuffer {
    int fd;
    uint32_t id;
};

void destroyFramebuffer(gbm_bo*, void* data) {
    auto* fb = static_cast<Framebuffer*>(data);
    if (fb->id) drmModeRmFB(fb->fd, fb->id);
    delete fb;
}

}  // namespace

void KmsDisplay::GbmDeviceFree::operator()(gbm_device* d) const { gbm_device_destroy(d); }
void KmsDisplay::GbmSurfaceFree::operator()(gbm_surface* s) const { gbm_surface_destroy(s); }

KmsDisplay::ModeBlob& KmsDisplay::ModeBlob::operator=(ModeBlob&& o) noexcept {
    if (this != &o) {
        if (id) drmModeDestroyPropertyBlob(fd, id);
        fd = o.fd;
        id = std::exchange(o.id, 0);
    }
    return *this;
}

KmsDisplay::ModeBlob::~ModeBlob() {
    if (id) drmModeDestroyPropertyBlob(fd, id);
}

KmsDisplay::KmsDisplay(KmsDisplayOptions options) : options_(std::move(options)) { setUp(); }

KmsDisplay::~KmsDisplay() {
    // A flip still in flight would complete into a framebuffer we are about
    // to remove; let it land first (bounded). Down first: the flip event
    // must not start the next frame (a frame asked for meanwhile, or a
    // pending one), whose paint callback would read an owner that is being
    // destroyed.
    up_ = false;
    due_ = false;
    waitForQueuedFlip();
    tearDown(true);
}

void KmsDisplay::log(const std::string& line) const {
    if (options_.log) options_.log(line);
}

std::string KmsDisplay::describe() const {
    if (!up_) return "kms (down: " + (problem_.empty() ? std::string("not set up") : problem_) + ")";
    return "kms " + pipeline_ + (egl_ ? ", " + egl_->describe() : std::string());
}

void KmsDisplay::fault(const std::string& message, bool reopen) {
    if (message != problem_) log(message + "; retrying");
    problem_ = message;
    if (pending_ && surface_) gbm_surface_release_buffer(surface_.get(), pending_);
    pending_ = nullptr;
    up_ = false;
    reopen_ = reopen_ || reopen;
    retryAt_ = monotonicUsec() + backoffMs_ * 1000;
    backoffMs_ = std::min(kMaxBackoffMs, backoffMs_ * 2);
}

void KmsDisplay::recovered() {
    if (!problem_.empty()) log("display back: " + pipeline_);
    else log("display: " + pipeline_);
    problem_.clear();
    up_ = true;
    retryAt_.reset();
    backoffMs_ = 250;
    busyMs_ = 2;
}

void KmsDisplay::releaseSlots() {
    for (gbm_bo** slot : {&pending_, &queued_, &active_}) {
        if (*slot && surface_) gbm_surface_release_buffer(surface_.get(), *slot);
        *slot = nullptr;
    }
    due_ = false;
}

void KmsDisplay::tearDown(bool closeDevice) {
    releaseSlots();
    renderer_.reset();
    egl_.reset();
    surface_.reset();
    modeBlob_ = ModeBlob();
    size_ = cv::Size();
    up_ = false;
    if (closeDevice) {
        gbm_.reset();
        device_.reset();
    }
}

void KmsDisplay::setUp() {
    retryAt_.reset();
    if (reopen_) {
        tearDown(true);
        reopen_ = false;
    }
    waitForQueuedFlip();

    // The choice: among every card while none is open (it may be any of
    // them), else on the open one (re-read: connectors and modes change).
    ChoiceResult result;
    std::vector<Card> cards;
    try {
        if (!device_) {
            std::vector<KmsDevice> devices;
            std::string problems;
            for (const std::string& path : cardPaths()) {
                try {
                    KmsDevice d = KmsDevice::open(path);
                    cards.push_back(d.describe(true));
                    devices.push_back(std::move(d));
                } catch (const std::exception& e) {
                    problems += std::string("; ") + e.what();
                }
            }
            result = chooseDisplay(cards, options_.request);
            if (const auto* e = std::get_if<ChoiceError>(&result)) return fault(e->message + problems, false);
            device_ = std::move(devices[std::get<DisplayChoice>(result).card]);
            ++generation_;
        } else {
            cards.push_back(device_->describe(true));
            result = chooseOnCard(cards[0], options_.request);
            if (const auto* e = std::get_if<ChoiceError>(&result)) return fault(e->message, false);
        }
    } catch (const std::exception& e) {
        return fault(e.what(), true);
    }
    const DisplayChoice& choice = std::get<DisplayChoice>(result);
    const Card& card = cards[choice.card];
    const Connector& connector = card.connectors[choice.connector];
    const Mode& mode = connector.modes[choice.mode];
    const int fd = device_->fd();
    // A card that another program holds would refuse only the commits at
    // the very end; asking first keeps a retry while it holds on to an
    // open and an ioctl, not a GBM surface, an EGL context and a frame.
    if (const int err = ownership(fd))
        return fault("Failed to become DRM master of " + card.path + ": " + errnoText(err), true);

    if (!gbm_) {
        gbm_.reset(gbm_create_device(fd));
        if (!gbm_) return fault("Failed to create a GBM device on " + card.path + ": " + std::strerror(errno), true);
    }
    // A new size or format needs a new surface, and with it a new EGL
    // surface, context and renderer; otherwise they are kept (the mode
    // set below is enough after a lost master or a replug).
    const cv::Size size(mode.width, mode.height);
    if (surface_ && (size != size_ || choice.format != format_)) tearDown(false);
    connectorId_ = connector.id;
    crtcId_ = card.crtcs[choice.crtc].id;
    planeId_ = card.planes[choice.plane].id;
    format_ = choice.format;
    connectorName_ = connector.name;
    connected_ = connector.status != ConnectorStatus::Disconnected;
    pipeline_ = describeChoice(cards, choice);

    if (!surface_) {
        // The bo format is XRGB8888 either way (the EGL config matches it);
        // an ARGB8888-only plane gets the same bytes as ARGB8888, whose
        // alpha the renderer writes as 1.
        const auto w = static_cast<uint32_t>(size.width), h = static_cast<uint32_t>(size.height);
        if (!choice.modifiers.empty())
            surface_.reset(gbm_surface_create_with_modifiers(gbm_.get(), w, h, GBM_FORMAT_XRGB8888,
                                                             choice.modifiers.data(),
                                                             static_cast<unsigned>(choice.modifiers.size())));
        // No modifier the GPU can render that the plane takes, or no
        // IN_FORMATS at all: implicit modifiers, which GBM_BO_USE_SCANOUT
        // makes scan-out-able.
        if (!surface_)
            surface_.reset(gbm_surface_create(gbm_.get(), w, h, GBM_FORMAT_XRGB8888,
                                              GBM_BO_USE_SCANOUT | GBM_BO_USE_RENDERING));
        if (!surface_)
            return fault("Failed to create a " + std::to_string(w) + "x" + std::to_string(h) + " GBM surface on " +
                             card.path + ": " + std::strerror(errno),
                         false);
        try {
            egl_.emplace(gl::EglContext::gbm(gbm_.get(), surface_.get()));
            gl::GlRenderer::Options o;
            o.target = gl::GlRenderer::Target::Surface;
            renderer_ = std::make_unique<gl::GlRenderer>(*egl_, o);
        } catch (const std::exception& e) {
            renderer_.reset();
            egl_.reset();
            surface_.reset();
            return fault(std::string("Failed to create the EGL context on ") + card.path + ": " + e.what(), false);
        }
        size_ = size;
        fresh_ = true;
    }

    drmModeModeInfo raw = device_->rawMode(connectorId_, choice.mode);
    uint32_t blob = 0;
    if (int r = drmModeCreatePropertyBlob(fd, &raw, sizeof raw, &blob); r != 0)
        return fault("Failed to create the mode blob on " + card.path + ": " + std::strerror(-r), false);
    modeBlob_ = ModeBlob(fd, blob);

    if (!renderPending()) return;
    // The whole state at once, checked before anything changes on screen:
    // a pipeline the hardware cannot do fails here with the screen as it was.
    if (const int err = commit(DRM_MODE_ATOMIC_TEST_ONLY | DRM_MODE_ATOMIC_ALLOW_MODESET))
        return fault("Failed to test the mode set " + pipeline_ + ": " + errnoText(err),
                     err == EACCES || err == EPERM || err == ENODEV);
    // The one commit allowed to change the mode: blocking, so when it
    // returns the first frame is on screen and the next commit is a flip.
    if (const int err = commit(DRM_MODE_ATOMIC_ALLOW_MODESET))
        return fault("Failed to set the mode " + pipeline_ + ": " + errnoText(err),
                     err == EACCES || err == EPERM || err == ENODEV);
    if (active_) gbm_surface_release_buffer(surface_.get(), active_);
    active_ = std::exchange(pending_, nullptr);
    ++shown_;
    recovered();
}

uint32_t KmsDisplay::framebufferFor(gbm_bo* bo, int* err) {
    if (auto* fb = static_cast<Framebuffer*>(gbm_bo_get_user_data(bo))) return fb->id;
    uint32_t handles[4] = {}, strides[4] = {}, offsets[4] = {};
    uint64_t modifiers[4] = {};
    const uint64_t modifier = gbm_bo_get_modifier(bo);
    const int planes = std::clamp(gbm_bo_get_plane_count(bo), 1, 4);
    for (int i = 0; i < planes; ++i) {
        handles[i] = gbm_bo_get_handle_for_plane(bo, i).u32;
        strides[i] = gbm_bo_get_stride_for_plane(bo, i);
        offsets[i] = gbm_bo_get_offset(bo, i);
        modifiers[i] = modifier;
    }
    uint32_t id = 0;
    const int fd = device_->fd();
    // An explicit modifier only where GBM knows it: a plane without
    // IN_FORMATS (bochs) rejects even DRM_FORMAT_MOD_INVALID passed as one.
    const int r = modifier != DRM_FORMAT_MOD_INVALID
                      ? drmModeAddFB2WithModifiers(fd, gbm_bo_get_width(bo), gbm_bo_get_height(bo), format_, handles,
                                                   strides, offsets, modifiers, &id, DRM_MODE_FB_MODIFIERS)
                      : drmModeAddFB2(fd, gbm_bo_get_width(bo), gbm_bo_get_height(bo), format_, handles, strides,
                                      offsets, &id, 0);
    if (r != 0) {
        *err = -r;
        return 0;
    }
    gbm_bo_set_user_data(bo, new Framebuffer{fd, id}, destroyFramebuffer);
    return id;
}

bool KmsDisplay::renderPending() {
    if (pending_) gbm_surface_release_buffer(surface_.get(), pending_);
    pending_ = nullptr;
    try {
        if (options_.paint) options_.paint(*renderer_, size_, fresh_);
        fresh_ = false;
        renderer_->draw(size_);
        egl_->swapBuffers();
    } catch (const std::exception& e) {
        fault(std::string("Failed to render a frame: ") + e.what(), false);
        return false;
    }
    gbm_bo* bo = gbm_surface_lock_front_buffer(surface_.get());
    if (!bo) {
        fault("Failed to lock the front buffer of the GBM surface: " + std::string(std::strerror(errno)), false);
        return false;
    }
    int err = 0;
    if (!framebufferFor(bo, &err)) {
        gbm_surface_release_buffer(surface_.get(), bo);
        fault("Failed to create a DRM framebuffer " + fourccName(format_) + " " + std::to_string(size_.width) + "x" +
                  std::to_string(size_.height) + ": " + errnoText(err),
              err == EACCES || err == EPERM || err == ENODEV);
        return false;
    }
    pending_ = bo;
    return true;
}

int KmsDisplay::commit(uint32_t flags) {
    const auto* fb = static_cast<const Framebuffer*>(gbm_bo_get_user_data(pending_));
    const DrmPtr<drmModeAtomicReq> req(drmModeAtomicAlloc());
    if (!req) return ENOMEM;
    std::string missing;
    auto add = [&](uint32_t object, const char* name, uint64_t value) {
        const uint32_t prop = device_->property(object, name);
        if (!prop) missing = name;
        else drmModeAtomicAddProperty(req.get(), object, prop, value);
    };
    if (flags & DRM_MODE_ATOMIC_ALLOW_MODESET) {
        // Route connector -> CRTC, give the CRTC its mode and turn it on.
        add(connectorId_, "CRTC_ID", crtcId_);
        add(crtcId_, "MODE_ID", modeBlob_.id);
        add(crtcId_, "ACTIVE", 1);
    }
    // The plane's full state every time (cheap, and a flip after a lost
    // master then cannot inherit someone else's plane geometry). SRC_* are
    // 16.16 fixed point.
    add(planeId_, "FB_ID", fb->id);
    add(planeId_, "CRTC_ID", crtcId_);
    add(planeId_, "SRC_X", 0);
    add(planeId_, "SRC_Y", 0);
    add(planeId_, "SRC_W", static_cast<uint64_t>(size_.width) << 16);
    add(planeId_, "SRC_H", static_cast<uint64_t>(size_.height) << 16);
    add(planeId_, "CRTC_X", 0);
    add(planeId_, "CRTC_Y", 0);
    add(planeId_, "CRTC_W", static_cast<uint64_t>(size_.width));
    add(planeId_, "CRTC_H", static_cast<uint64_t>(size_.height));
    if (!missing.empty()) return EINVAL;  // a driver without the atomic property set; reported as such
    const int r = drmModeAtomicCommit(device_->fd(), req.get(), flags, this);
    return r < 0 ? -r : 0;
}

void KmsDisplay::commitPending() {
    const int err = commit(DRM_MODE_ATOMIC_NONBLOCK | DRM_MODE_PAGE_FLIP_EVENT);
    if (err == 0) {
        queued_ = std::exchange(pending_, nullptr);
        busyMs_ = 2;
        if (up_) retryAt_.reset();
        return;
    }
    if (err == EBUSY) {
        // The kernel has not finished a commit of ours (or of a program that
        // had the display before): same frame again shortly, not a re-set-up.
        if (busyMs_ == 2) log("Failed to commit a frame " + pipeline_ + ": " + errnoText(err) + "; retrying");
        retryAt_ = monotonicUsec() + busyMs_ * 1000;
        busyMs_ = std::min<uint64_t>(busyMs_ * 2, 1000);
        return;
    }
    // Anything else needs the pipeline set up again: a lost master, a
    // vanished connector, a mode no longer valid.
    fault("Failed to commit a frame " + pipeline_ + ": " + errnoText(err),
          err == EACCES || err == EPERM || err == ENODEV);
}

void KmsDisplay::requestFrame() {
    if (!up_) return;
    if (queued_) {
        // One frame in flight at most: the flip event draws the next.
        due_ = true;
        return;
    }
    // Not drawn at all for a device that has gone: Mesa's software path
    // (kms_swrast, which virtio-gpu and USB displays use) crashes in
    // eglSwapBuffers on it. Nor for a display that another program holds,
    // whose commit would only be refused.
    if (const int err = ownership(device_->fd()))
        return fault("Failed to commit a frame " + pipeline_ + ": " + errnoText(err), true);
    if (!renderPending()) return;
    commitPending();
}

void KmsDisplay::onFlip() {
    if (!queued_) return;  // an event of a commit from before a re-set-up
    if (active_) gbm_surface_release_buffer(surface_.get(), active_);
    active_ = std::exchange(queued_, nullptr);
    ++shown_;
    if (!up_) return;
    if (pending_) {
        commitPending();
    } else if (due_) {
        due_ = false;
        requestFrame();
    }
}

void KmsDisplay::handleEvents() {
    if (!device_) return;
    drmEventContext ctx{};
    ctx.version = 3;  // page_flip_handler2: the CRTC id comes with the event
    ctx.page_flip_handler2 = [](int, unsigned, unsigned, unsigned, unsigned, void* data) {
        static_cast<KmsDisplay*>(data)->onFlip();
    };
    if (drmHandleEvent(device_->fd(), &ctx) != 0 && errno != EAGAIN && errno != EINTR)
        fault("Failed to read DRM events on " + device_->path() + ": " + errnoText(errno), true);
}

void KmsDisplay::waitForQueuedFlip() {
    if (!queued_ || !device_) return;
    // Bounded: a flip normally lands within a refresh; a device that stops
    // answering must not hang the daemon.
    for (int i = 0; i < 10 && queued_; ++i) {
        pollfd p{device_->fd(), POLLIN, 0};
        if (poll(&p, 1, 20) > 0) handleEvents();
    }
    if (queued_ && surface_) gbm_surface_release_buffer(surface_.get(), queued_);
    queued_ = nullptr;
}

void KmsDisplay::retry() {
    retryAt_.reset();
    if (up_) {
        if (pending_) commitPending();  // after EBUSY
        return;
    }
    setUp();
    if (up_) requestFrame();  // the latest frame, as the daemon set it
}

void KmsDisplay::checkConnector() {
    if (!device_ || !up_) return;
    // A card that went away, or was taken, reads as a disconnected
    // connector, which would wait for a reconnection that cannot come on
    // this fd; the display goes down instead, as at the next frame.
    if (const int err = ownership(device_->fd()))
        return fault("Failed to read " + connectorName_ + " on " + device_->path() + ": " + errnoText(err), true);
    const DrmPtr<drmModeConnector> c(drmModeGetConnectorCurrent(device_->fd(), connectorId_));
    const bool connected = c && c->connection != DRM_MODE_DISCONNECTED;
    if (connected == connected_) return;
    connected_ = connected;
    if (!connected) {
        // Commits go on (the CRTC keeps running without a sink); nothing to
        // recover until something is plugged in again.
        log(connectorName_ + " on " + device_->path() + " disconnected; waiting for a display");
        return;
    }
    // Whatever is plugged in now may want another mode: set up again.
    log(connectorName_ + " on " + device_->path() + " connected again; setting the mode");
    up_ = false;
    problem_ = connectorName_ + " reconnected";
    retryAt_ = monotonicUsec();
}

cv::Mat KmsDisplay::snapshot() {
    cv::Mat out;
    if (!up_ || !renderer_) return out;
    // Drawing into a device that has gone can crash (requestFrame()).
    if (ownership(device_->fd()) == ENODEV) {
        fault("Failed to read the output image back from " + device_->path() + ": " + errnoText(ENODEV), true);
        return out;
    }
    try {
        // Drawn again into the back buffer and read before any swap: the
        // buffers on screen are never read (they may be tiled, or busy).
        if (options_.paint) options_.paint(*renderer_, size_, fresh_);
        fresh_ = false;
        renderer_->draw(size_);
        renderer_->readback(out);
    } catch (const std::exception& e) {
        log(std::string("Failed to read the output image back: ") + e.what());
        out.release();
    }
    return out;
}

}  // namespace keystone::drivers::kms
