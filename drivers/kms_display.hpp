// The projector on DRM/KMS: atomic mode setting only, rendering with the GL
// renderer straight into a GBM surface that the chosen plane scans out.
// Only built with KEYSTONE_KMS.
//
// Frames and slots. A frame is drawn into the EGL window surface, swapped,
// and its gbm_bo locked; the bo then moves through three slots:
//   pending  locked, not yet accepted by the kernel (a commit that answered
//            EBUSY is retried with the same bo);
//   queued   committed with DRM_MODE_ATOMIC_NONBLOCK | PAGE_FLIP_EVENT, its
//            flip event not yet read;
//   active   on screen.
// The page-flip event moves queued to active and gives the old active bo
// back to the surface; only then is the next frame drawn (a frame asked for
// meanwhile is remembered, not queued: at most one frame is in flight and
// rendering never runs ahead of scan-out). The DRM framebuffer of a bo is
// made once and cached in the bo's user data, so a surface's few buffers
// cost one drmModeAddFB2 each for the life of the surface.
//
// Set-up: choose the pipeline (kms_choice.hpp), create the GBM surface
// (with the plane's modifiers where it lists them), the EGL context on it,
// draw a first frame, check the whole state with a TEST_ONLY commit, then
// set it with one blocking ALLOW_MODESET commit. Later commits change only
// the plane's framebuffer and never allow a mode set.
//
// Faults keep the display object alive and are retried with back-off
// (250 ms doubling to 8 s), each new problem logged once as
// "Failed to ...: <strerror>":
//   EACCES          DRM master lost (another program took the display; the
//                   kernel refuses commits from anyone but the master with
//                   EACCES, EPERM is taken alike): the device is closed and
//                   opened again, which makes us master again once the other
//                   program lets go. While it holds on, a retry is an open
//                   and one ioctl: mastership is asked for before anything
//                   is built on the device;
//   EBUSY           the kernel still has a commit in progress: the same
//                   frame is committed again shortly (2 ms doubling to 1 s),
//                   logged once, the display staying up;
//   ENODEV          the device went away: closed, and the cards looked at
//                   again at each retry (a card plugged back in may come
//                   back under another node);
//   other errors    (a connector that vanished, a mode that is gone) the
//                   pipeline is chosen and set up again.
// Before each frame (and in checkConnector()) one ioctl asks whether the
// device is still there and ours: nothing is drawn into a device that has
// gone, which Mesa's software path (kms_swrast, seen on virtio-gpu) does not
// survive, and a display taken by another program is noticed even while no
// frame is asked for. A device that goes away in the middle of a
// frame is not covered by this.
// A connector that is unplugged and plugged again (seen by checkConnector(),
// once a second from the daemon) gets a full set-up, with the preferred
// mode of whatever is now plugged in.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <utility>

#include "drivers/kms_choice.hpp"
#include "drivers/kms_device.hpp"
#include "gl/egl_context.hpp"
#include "gl/gl_renderer.hpp"

struct gbm_bo;
struct gbm_device;
struct gbm_surface;

namespace keystone::drivers::kms {

struct KmsDisplayOptions {
    DisplayRequest request;
    // One line per problem and per recovery.
    std::function<void(const std::string&)> log;
    // Sets the renderer up for the frame about to be drawn at `size`;
    // `fresh`: a renderer that has been given nothing yet (new, or rebuilt
    // after a mode change), so content must be set again.
    std::function<void(gl::Renderer& renderer, cv::Size size, bool fresh)> paint;
};

class KmsDisplay {
public:
    // Tries the set-up once; a failure leaves the display down, retried at
    // retryAtUsec(). Does not throw for device problems.
    explicit KmsDisplay(KmsDisplayOptions options);
    ~KmsDisplay();
    KmsDisplay(const KmsDisplay&) = delete;
    KmsDisplay& operator=(const KmsDisplay&) = delete;

    // "kms /dev/dri/card1 HDMI-A-1 1920x1080@60.00 ..., OpenGL ES ..." or
    // "kms (down: why)".
    std::string describe() const;
    bool up() const { return up_; }
    const std::string& problem() const { return problem_; }
    // The scanned-out size; empty while down.
    cv::Size size() const { return up_ ? size_ : cv::Size(); }
    // The DRM fd to poll for EPOLLIN (then call handleEvents()); -1 when no
    // device is open. Changes only in retry(); generation() counts the
    // devices opened, so a reopened fd with the same number is noticed.
    int fd() const { return device_ ? device_->fd() : -1; }
    uint64_t generation() const { return generation_; }
    // The renderer drawing the frames; nullptr while down.
    const gl::GlRenderer* renderer() const { return up_ ? renderer_.get() : nullptr; }

    // Draws and commits a frame now when none is in flight, else on the
    // next page-flip event.
    void requestFrame();
    // Reads the DRM events (page flips) waiting on fd().
    void handleEvents();
    // CLOCK_MONOTONIC microseconds at which retry() is due; none when
    // nothing waits.
    std::optional<uint64_t> retryAtUsec() const { return retryAt_; }
    void retry();
    // Looks at the connector's state without probing it; a reconnection
    // schedules a new set-up. A device that has gone, or that another
    // program took, takes the display down as a failed commit would.
    void checkConnector();
    // The frame as it would be drawn now, read back (BGR8); empty while down.
    cv::Mat snapshot();
    uint64_t framesShown() const { return shown_; }

private:
    struct GbmDeviceFree {
        void operator()(gbm_device* d) const;
    };
    struct GbmSurfaceFree {
        void operator()(gbm_surface* s) const;
    };
    // A MODE_ID property blob, destroyed with the display or a new mode.
    struct ModeBlob {
        int fd = -1;
        uint32_t id = 0;
        ModeBlob() = default;
        ModeBlob(int f, uint32_t i) : fd(f), id(i) {}
        ModeBlob(ModeBlob&& o) noexcept : fd(o.fd), id(std::exchange(o.id, 0)) {}
        ModeBlob& operator=(ModeBlob&& o) noexcept;
        ~ModeBlob();
    };

    void setUp();
    void tearDown(bool closeDevice);
    void releaseSlots();
    // Draws, swaps and locks a new pending bo; false (after fault()) on failure.
    bool renderPending();
    // 0 or the errno of drmModeAtomicCommit for the pending bo.
    int commit(uint32_t flags);
    void commitPending();
    void onFlip();
    void waitForQueuedFlip();
    uint32_t framebufferFor(gbm_bo* bo, int* err);
    void fault(const std::string& message, bool reopen);
    void recovered();
    void log(const std::string& line) const;

    KmsDisplayOptions options_;

    // Declared in the order they are built; destroyed in reverse: the
    // renderer and its EGL context (whose surface owns the bos, whose user
    // data removes the framebuffers) before the GBM surface and device, the
    // fd last.
    std::optional<KmsDevice> device_;
    std::unique_ptr<gbm_device, GbmDeviceFree> gbm_;
    ModeBlob modeBlob_;
    std::unique_ptr<gbm_surface, GbmSurfaceFree> surface_;
    std::optional<gl::EglContext> egl_;
    std::unique_ptr<gl::GlRenderer> renderer_;

    // The pipeline in use.
    uint32_t connectorId_ = 0, crtcId_ = 0, planeId_ = 0;
    uint32_t format_ = kXrgb8888;
    std::string connectorName_;
    std::string pipeline_;  // describeChoice()
    cv::Size size_;         // surface = mode size
    bool connected_ = true;

    gbm_bo* pending_ = nullptr;
    gbm_bo* queued_ = nullptr;
    gbm_bo* active_ = nullptr;
    bool due_ = false;
    bool fresh_ = true;

    bool up_ = false;
    bool reopen_ = false;
    uint64_t generation_ = 0;
    std::optional<uint64_t> retryAt_;
    uint64_t backoffMs_ = 250;
    uint64_t busyMs_ = 2;
    std::string problem_;
    uint64_t shown_ = 0;
};

}  // namespace keystone::drivers::kms
