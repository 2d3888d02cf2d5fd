// KmsDisplay's fault handling (kms_display.hpp) against a real kernel
// driver: the DRM master taken by another program, a commit refused with
// EBUSY while an earlier one is still in flight, and the card unplugged and
// plugged back. Each skips where the machine has no usable DRM display, or
// lacks what the test needs to cause the fault (vgem for a fence; the
// explicit opt-in to unplug the card). tests/vm/kms_virtio_gpu.sh runs them
// on virtio-gpu in a qemu guest, with both, and fails if any of them skips
// there.
#include <gtest/gtest.h>

#ifdef KEYSTONE_HAVE_KMS
#include <fcntl.h>
#include <linux/dma-buf.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <xf86drm.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "drivers/kms_choice.hpp"
#include "drivers/kms_device.hpp"
#include "drivers/kms_display.hpp"
#include "drivers/unique_fd.hpp"

namespace keystone::drivers::kms {
namespace {

uint64_t nowUsec() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<uint64_t>(ts.tv_sec) * 1000000u + static_cast<uint64_t>(ts.tv_nsec) / 1000u;
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// A display on whatever card the machine has, painting a plain picture, its
// log lines and frames drawn counted.
struct Harness {
    std::vector<std::string> logs;
    int painted = 0;
    KmsDisplayOptions options() {
        KmsDisplayOptions o;
        o.log = [this](const std::string& l) { logs.push_back(l); };
        o.paint = [this](gl::Renderer& r, cv::Size size, bool fresh) {
            ++painted;
            if (fresh) r.setContent(cv::Mat(size, CV_8UC3, cv::Scalar(255, 0, 0)));
        };
        return o;
    }
    std::string lastLog() const { return logs.empty() ? std::string() : logs.back(); }
};

// Why this machine cannot run a display test, or nothing.
std::optional<std::string> noDisplay() {
    if (cardPaths().empty()) return "no /dev/dri/card* on this machine";
    const ChoiceResult choice = chooseDisplay(describeCards(nullptr), {});
    if (const auto* e = std::get_if<ChoiceError>(&choice)) return "no usable display: " + e->message;
    return std::nullopt;
}

// Draws `n` frames, each one flipped before the next is asked for.
::testing::AssertionResult showFrames(KmsDisplay& display, int n) {
    const uint64_t before = display.framesShown();
    for (int i = 0; i < n; ++i) {
        if (!display.up())
            return ::testing::AssertionFailure() << "down after " << i << " frames: " << display.problem();
        display.requestFrame();
        pollfd p{display.fd(), POLLIN, 0};
        if (poll(&p, 1, 2000) != 1) return ::testing::AssertionFailure() << "no page-flip event within 2 s";
        display.handleEvents();
    }
    if (display.framesShown() < before + static_cast<uint64_t>(n))
        return ::testing::AssertionFailure() << "shown " << display.framesShown() - before << " of " << n;
    return ::testing::AssertionSuccess();
}

// Waits until the display's retry is due and runs it: when the call began
// and ended, and the next retry it scheduled.
struct RetryTiming {
    uint64_t started = 0, finished = 0;
    std::optional<uint64_t> next;
};
RetryTiming retryWhenDue(KmsDisplay& display) {
    RetryTiming t;
    if (const auto at = display.retryAtUsec()) {
        const uint64_t now = nowUsec();
        if (*at > now) std::this_thread::sleep_for(std::chrono::microseconds(*at - now));
    }
    t.started = nowUsec();
    display.retry();
    t.finished = nowUsec();
    t.next = display.retryAtUsec();
    return t;
}

// The back-off that retry() chose: `next` lies `ms` after a moment within
// the call.
::testing::AssertionResult backedOff(const RetryTiming& t, uint64_t ms) {
    if (!t.next) return ::testing::AssertionFailure() << "no retry scheduled";
    if (*t.next < t.started + ms * 1000 || *t.next > t.finished + ms * 1000) {
        const auto after = static_cast<int64_t>(*t.next) - static_cast<int64_t>(t.finished);
        return ::testing::AssertionFailure() << "next retry " << after / 1000 << " ms after the call, not " << ms
                                             << " ms after a moment in it";
    }
    return ::testing::AssertionSuccess();
}

std::string deviceName(int fd) {
    char* name = drmGetDeviceNameFromFd2(fd);
    std::string s = name ? name : "";
    std::free(name);
    return s;
}

// The pipeline the display chose, as ids, read on a second (not master) fd
// of its card: the same choice as the display's, from the same state.
struct Pipeline {
    uint32_t connector = 0, crtc = 0, plane = 0;
};
Pipeline pipelineOf(KmsDevice& device, const DisplayRequest& request) {
    Pipeline p;
    const Card card = device.describe(false);
    const ChoiceResult result = chooseOnCard(card, request);
    if (const auto* c = std::get_if<DisplayChoice>(&result)) {
        p.connector = card.connectors[c->connector].id;
        p.crtc = card.crtcs[c->crtc].id;
        p.plane = card.planes[c->plane].id;
    }
    return p;
}

uint64_t propertyValue(int fd, uint32_t object, uint32_t type, const std::string& name) {
    const DrmPtr<drmModeObjectProperties> props(drmModeObjectGetProperties(fd, object, type));
    if (!props) return 0;
    for (uint32_t i = 0; i < props->count_props; ++i) {
        const DrmPtr<drmModePropertyRes> prop(drmModeGetProperty(fd, props->props[i]));
        if (prop && name == prop->name) return props->prop_values[i];
    }
    return 0;
}

// Another program on the display: takes the DRM master the display gave up
// and turns the pipeline off (no plane, no mode), as a program that shows
// something else (or nothing) would.
TEST(KmsDisplayFaults, LosesTheMasterAndTakesItBack) {
    if (const auto why = noDisplay()) GTEST_SKIP() << *why;
    Harness h;
    KmsDisplay display(h.options());
    if (!display.up()) GTEST_SKIP() << "the display could not be set up (another DRM master?): " << display.problem();
    ASSERT_TRUE(showFrames(display, 3));
    const std::string path = deviceName(display.fd());
    ASSERT_FALSE(path.empty());
    ASSERT_EQ(drmIsMaster(display.fd()), 1);
    const uint64_t generation = display.generation();

    // The master that was ours may be dropped without privileges; no master
    // left, the next open of the card node becomes master.
    ASSERT_EQ(drmDropMaster(display.fd()), 0) << std::strerror(errno);
    std::optional<KmsDevice> other(KmsDevice::open(path));
    ASSERT_EQ(drmIsMaster(other->fd()), 1) << "a new open of " << path << " did not become master";
    const Pipeline p = pipelineOf(*other, {});
    ASSERT_NE(p.plane, 0u);
    {
        const DrmPtr<drmModeAtomicReq> req(drmModeAtomicAlloc());
        drmModeAtomicAddProperty(req.get(), p.plane, other->property(p.plane, "FB_ID"), 0);
        drmModeAtomicAddProperty(req.get(), p.plane, other->property(p.plane, "CRTC_ID"), 0);
        drmModeAtomicAddProperty(req.get(), p.connector, other->property(p.connector, "CRTC_ID"), 0);
        drmModeAtomicAddProperty(req.get(), p.crtc, other->property(p.crtc, "MODE_ID"), 0);
        drmModeAtomicAddProperty(req.get(), p.crtc, other->property(p.crtc, "ACTIVE"), 0);
        ASSERT_EQ(drmModeAtomicCommit(other->fd(), req.get(), DRM_MODE_ATOMIC_ALLOW_MODESET, nullptr), 0)
            << "the other master could not turn the display off: " << std::strerror(errno);
    }

    // What the kernel answers a program that is not master: EACCES (not
    // EPERM), which the display takes for a lost master. (An empty request
    // would not reach the kernel: libdrm answers it with 0 itself.)
    {
        const DrmPtr<drmModeAtomicReq> req(drmModeAtomicAlloc());
        drmModeAtomicAddProperty(req.get(), p.crtc, other->property(p.crtc, "ACTIVE"), 0);
        EXPECT_EQ(drmModeAtomicCommit(display.fd(), req.get(), DRM_MODE_ATOMIC_TEST_ONLY, nullptr), -EACCES);
        EXPECT_EQ(drmAuthMagic(display.fd(), 0), -EACCES);
    }

    // The next frame finds the master gone: not drawn, down, said once,
    // retried soon.
    const int painted = h.painted;
    const uint64_t faulted = nowUsec();
    display.requestFrame();
    EXPECT_FALSE(display.up());
    EXPECT_TRUE(contains(display.problem(), std::strerror(EACCES))) << display.problem();
    EXPECT_TRUE(contains(display.problem(), "DRM master")) << display.problem();
    EXPECT_EQ(h.lastLog(), display.problem() + "; retrying");
    EXPECT_TRUE(contains(display.describe(), "down")) << display.describe();
    ASSERT_TRUE(display.retryAtUsec());
    EXPECT_GE(*display.retryAtUsec(), faulted + 250000);
    EXPECT_LE(*display.retryAtUsec(), nowUsec() + 250000);

    // While the other program holds on: down at every retry, the back-off
    // doubling, the problem (now that of the set-up) logged once, nothing
    // drawn.
    std::size_t logged = 0;
    for (const uint64_t ms : {500, 1000, 2000}) {
        const RetryTiming t = retryWhenDue(display);
        EXPECT_FALSE(display.up());
        EXPECT_TRUE(contains(display.problem(), "DRM master")) << display.problem();
        EXPECT_TRUE(backedOff(t, ms));
        if (ms == 500) {
            EXPECT_EQ(h.lastLog(), display.problem() + "; retrying");
            logged = h.logs.size();
        } else {
            EXPECT_EQ(h.logs.size(), logged) << h.lastLog();
        }
    }
    EXPECT_EQ(h.painted, painted);
    EXPECT_EQ(drmIsMaster(other->fd()), 1);

    // The other program lets go: the next retry is master again, sets the
    // mode again and flips.
    other.reset();
    retryWhenDue(display);
    ASSERT_TRUE(display.up()) << display.problem();
    EXPECT_TRUE(display.problem().empty());
    EXPECT_FALSE(display.retryAtUsec());
    EXPECT_TRUE(contains(h.lastLog(), "display back: ")) << h.lastLog();
    EXPECT_GT(display.generation(), generation);
    EXPECT_EQ(drmIsMaster(display.fd()), 1);
    EXPECT_EQ(propertyValue(display.fd(), p.crtc, DRM_MODE_OBJECT_CRTC, "ACTIVE"), 1u);
    EXPECT_NE(propertyValue(display.fd(), p.plane, DRM_MODE_OBJECT_PLANE, "FB_ID"), 0u);
    ASSERT_TRUE(showFrames(display, 3));
}

// vgem's ioctls (include/uapi/drm/vgem_drm.h), which libdrm has no header
// for: a fence attached to a buffer, signalled when the test says so.
struct VgemFenceAttach {
    uint32_t handle, flags, outFence, pad;
};
struct VgemFenceSignal {
    uint32_t fence, flags;
};
constexpr uint32_t kVgemFenceWrite = 0x1;
constexpr unsigned long kVgemFenceAttach = DRM_IOWR(DRM_COMMAND_BASE + 0x1, VgemFenceAttach);
constexpr unsigned long kVgemFenceSignal = DRM_IOW(DRM_COMMAND_BASE + 0x2, VgemFenceSignal);

// A sync_file that signals only when signal() is called (or after vgem's
// own timeout of 10 s): a write fence on a vgem buffer, exported through
// the buffer's dma-buf as what a reader would wait for.
class HeldFence {
public:
    // Empty, with the reason in `why`, without a vgem card node to open.
    static std::optional<HeldFence> make(std::string* why) {
        HeldFence f;
        for (const std::string& path : cardPaths()) {
            UniqueFd fd(::open(path.c_str(), O_RDWR | O_CLOEXEC));
            if (!fd) continue;
            drmVersionPtr v = drmGetVersion(fd.get());
            const bool vgem = v && v->name && std::string(v->name) == "vgem";
            drmFreeVersion(v);
            if (vgem) {
                f.vgem_ = std::move(fd);
                break;
            }
        }
        if (!f.vgem_) {
            *why = "no vgem card (modprobe vgem): its fences hold a commit in flight";
            return std::nullopt;
        }
        auto failed = [why](const std::string& what) {
            *why = what + ": " + std::strerror(errno);
            return std::nullopt;
        };
        drm_mode_create_dumb dumb{};
        dumb.width = 64;
        dumb.height = 64;
        dumb.bpp = 32;
        if (drmIoctl(f.vgem_.get(), DRM_IOCTL_MODE_CREATE_DUMB, &dumb) != 0) return failed("vgem: create a buffer");
        VgemFenceAttach attach{};
        attach.handle = dumb.handle;
        attach.flags = kVgemFenceWrite;
        if (drmIoctl(f.vgem_.get(), kVgemFenceAttach, &attach) != 0) return failed("vgem: attach a fence");
        f.fence_ = attach.outFence;
        int dmabuf = -1;
        if (drmPrimeHandleToFD(f.vgem_.get(), dumb.handle, DRM_CLOEXEC, &dmabuf) != 0)
            return failed("vgem: export the buffer");
        const UniqueFd buffer(dmabuf);
        dma_buf_export_sync_file sync{};
        sync.flags = DMA_BUF_SYNC_READ;
        if (ioctl(buffer.get(), DMA_BUF_IOCTL_EXPORT_SYNC_FILE, &sync) != 0)
            return failed("export the vgem buffer's fence as a sync_file");
        f.syncFile_.reset(sync.fd);
        return f;
    }
    int syncFile() const { return syncFile_.get(); }
    bool signal() {
        VgemFenceSignal s{fence_, 0};
        return drmIoctl(vgem_.get(), kVgemFenceSignal, &s) == 0;
    }

private:
    UniqueFd vgem_;
    UniqueFd syncFile_;
    uint32_t fence_ = 0;
};

// A commit still in flight on the display's CRTC (one of ours that is
// waiting for its fence, as a commit of a program that had the display
// before may be): the display's next commit is refused with EBUSY, the
// display stays up and commits the same frame again, with back-off, until
// the kernel takes it.
TEST(KmsDisplayFaults, CommitsAgainWhileTheKernelIsBusy) {
    if (const auto why = noDisplay()) GTEST_SKIP() << *why;
    std::string why;
    std::optional<HeldFence> fence = HeldFence::make(&why);
    if (!fence) GTEST_SKIP() << why;
    Harness h;
    KmsDisplay display(h.options());
    if (!display.up()) GTEST_SKIP() << "the display could not be set up (another DRM master?): " << display.problem();
    ASSERT_TRUE(showFrames(display, 3));

    // The frame on screen again, on the display's own fd (where its
    // framebuffer is valid), but only once the fence signals.
    KmsDevice second = KmsDevice::open(deviceName(display.fd()));
    const Pipeline p = pipelineOf(second, {});
    ASSERT_NE(p.plane, 0u);
    const uint64_t fb = propertyValue(display.fd(), p.plane, DRM_MODE_OBJECT_PLANE, "FB_ID");
    ASSERT_NE(fb, 0u);
    {
        const DrmPtr<drmModeAtomicReq> req(drmModeAtomicAlloc());
        drmModeAtomicAddProperty(req.get(), p.plane, second.property(p.plane, "FB_ID"), fb);
        drmModeAtomicAddProperty(req.get(), p.plane, second.property(p.plane, "CRTC_ID"), p.crtc);
        drmModeAtomicAddProperty(req.get(), p.plane, second.property(p.plane, "IN_FENCE_FD"),
                                 static_cast<uint64_t>(fence->syncFile()));
        ASSERT_EQ(drmModeAtomicCommit(display.fd(), req.get(), DRM_MODE_ATOMIC_NONBLOCK, nullptr), 0)
            << std::strerror(errno);
    }

    const uint64_t shown = display.framesShown();
    const std::size_t logsBefore = h.logs.size();
    const uint64_t asked = nowUsec();
    display.requestFrame();
    EXPECT_TRUE(display.up()) << display.problem();
    ASSERT_EQ(h.logs.size(), logsBefore + 1);
    EXPECT_TRUE(contains(h.lastLog(), std::strerror(EBUSY))) << h.lastLog();
    EXPECT_TRUE(contains(h.lastLog(), "; retrying")) << h.lastLog();
    ASSERT_TRUE(display.retryAtUsec());
    EXPECT_GE(*display.retryAtUsec(), asked + 2000);
    EXPECT_LE(*display.retryAtUsec(), nowUsec() + 2000);

    // Still held: refused again, the wait doubling, logged only the once.
    for (const uint64_t ms : {4, 8, 16, 32}) {
        const RetryTiming t = retryWhenDue(display);
        EXPECT_TRUE(display.up());
        EXPECT_TRUE(backedOff(t, ms));
    }
    EXPECT_EQ(h.logs.size(), logsBefore + 1) << h.lastLog();
    EXPECT_EQ(display.framesShown(), shown);

    // Let go: the same frame goes through at a retry, then flips as ever.
    ASSERT_TRUE(fence->signal()) << std::strerror(errno);
    const uint64_t deadline = nowUsec() + 3000000;
    while (display.retryAtUsec() && nowUsec() < deadline) retryWhenDue(display);
    EXPECT_FALSE(display.retryAtUsec());
    pollfd pfd{display.fd(), POLLIN, 0};
    ASSERT_EQ(poll(&pfd, 1, 2000), 1) << "no page-flip event for the frame committed again";
    display.handleEvents();
    EXPECT_EQ(display.framesShown(), shown + 1);
    EXPECT_TRUE(display.up());
    ASSERT_TRUE(showFrames(display, 3));
}

// The PCI device behind a card node: /sys/class/drm/cardN/device leads to
// the driver's device (virtio0 for virtio-gpu), whose ancestors include
// the PCI function.
std::filesystem::path pciDeviceOf(const std::string& cardPath) {
    namespace fs = std::filesystem;
    std::error_code ec;
    fs::path dir = fs::canonical(fs::path("/sys/class/drm") / fs::path(cardPath).filename() / "device", ec);
    for (; !ec && !dir.empty() && dir != dir.root_path(); dir = dir.parent_path()) {
        const fs::path subsystem = fs::read_symlink(dir / "subsystem", ec);
        if (!ec && subsystem.filename() == "pci" && fs::exists(dir / "remove")) return dir;
        ec.clear();
    }
    return {};
}

bool writeSysfs(const std::filesystem::path& file, const char* value) {
    std::ofstream out(file);
    out << value;
    out.close();
    return static_cast<bool>(out);
}

// Removes the display's card (the kernel's PCI remove: the driver's path of
// a hot-unplug), lets `notice` find out, checks that the display is down
// and stays down without the card, and brings the card back with a PCI
// rescan.
void unplugAndReplug(KmsDisplay& display, Harness& h, const std::function<void()>& notice) {
    const std::string path = deviceName(display.fd());
    const std::filesystem::path pci = pciDeviceOf(path);
    ASSERT_FALSE(pci.empty()) << path << " is not on a PCI device";
    const uint64_t generation = display.generation();
    ASSERT_TRUE(writeSysfs(pci / "remove", "1")) << "write " << (pci / "remove").string();
    for (int i = 0; i < 100 && std::filesystem::exists(path); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    ASSERT_FALSE(std::filesystem::exists(path)) << path << " still there after the PCI remove";

    const int painted = h.painted;
    notice();
    EXPECT_EQ(h.painted, painted) << "a frame drawn into a device that has gone";
    EXPECT_FALSE(display.up());
    EXPECT_TRUE(contains(display.problem(), std::strerror(ENODEV))) << display.problem();
    EXPECT_EQ(h.lastLog(), display.problem() + "; retrying");
    EXPECT_TRUE(display.retryAtUsec());

    // Without the card: the dead device closed, down, still retrying.
    for (int i = 0; i < 2; ++i) {
        retryWhenDue(display);
        EXPECT_FALSE(display.up());
        EXPECT_EQ(display.fd(), -1);
        EXPECT_TRUE(display.retryAtUsec());
    }
    EXPECT_TRUE(contains(display.describe(), "down")) << display.describe();

    ASSERT_TRUE(writeSysfs("/sys/bus/pci/rescan", "1"));
    const uint64_t deadline = nowUsec() + 10000000;
    while (noDisplay() && nowUsec() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    ASSERT_FALSE(noDisplay()) << "no display after the PCI rescan: " << *noDisplay();

    retryWhenDue(display);
    ASSERT_TRUE(display.up()) << display.problem();
    EXPECT_TRUE(contains(h.lastLog(), "display back: ")) << h.lastLog();
    EXPECT_GT(display.generation(), generation);
    EXPECT_FALSE(display.retryAtUsec());
}

// The card removed from under the display and put back, twice: noticed at
// the next frame (which is then not drawn: see requestFrame()), and by the
// once-a-second look at the connector. The display goes down with ENODEV,
// closes the dead device, keeps retrying without a card, and is back on the
// card the PCI rescan finds. It really removes the machine's display device,
// so it runs only where KEYSTONE_TEST_KMS_UNPLUG=1 says that may be done
// (the throw-away guest of tests/vm).
TEST(KmsDisplayFaults, SurvivesTheCardBeingUnplugged) {
    if (const auto why = noDisplay()) GTEST_SKIP() << *why;
    const char* optIn = std::getenv("KEYSTONE_TEST_KMS_UNPLUG");
    if (!optIn || std::string(optIn) != "1")
        GTEST_SKIP() << "removes the card's PCI device: only with KEYSTONE_TEST_KMS_UNPLUG=1 (tests/vm does)";
    Harness h;
    KmsDisplay display(h.options());
    if (!display.up()) GTEST_SKIP() << "the display could not be set up (another DRM master?): " << display.problem();
    ASSERT_TRUE(showFrames(display, 3));

    ASSERT_NO_FATAL_FAILURE(unplugAndReplug(display, h, [&] { display.requestFrame(); }));
    ASSERT_TRUE(showFrames(display, 3));
    ASSERT_NO_FATAL_FAILURE(unplugAndReplug(display, h, [&] { display.checkConnector(); }));
    ASSERT_TRUE(showFrames(display, 3));
}

}  // namespace
}  // namespace keystone::drivers::kms
#endif
