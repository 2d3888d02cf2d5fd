// KmsOutput (daemon/kms_output.hpp), the daemon's output path to DRM/KMS,
// against a real kernel driver: the DRM master taken by another program and
// given back, after which page flips must arrive again and the picture keep
// changing. Skips where the machine has no usable DRM display;
// tests/vm/kms_virtio_gpu.sh runs it on virtio-gpu in a qemu guest, where it
// must pass.
#include <gtest/gtest.h>

#ifdef KEYSTONE_HAVE_KMS
#include <xf86drm.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <set>
#include <string>

#include "daemon/event_loop.hpp"
#include "daemon/kms_output.hpp"
#include "drivers/kms_choice.hpp"
#include "drivers/kms_device.hpp"

namespace keystone::daemon {
namespace {

namespace kms = drivers::kms;

std::optional<std::string> noDisplay() {
    if (kms::cardPaths().empty()) return "no /dev/dri/card* on this machine";
    const kms::ChoiceResult choice = kms::chooseDisplay(kms::describeCards(nullptr), {});
    if (const auto* e = std::get_if<kms::ChoiceError>(&choice)) return "no usable display: " + e->message;
    return std::nullopt;
}

std::string deviceName(int fd) {
    char* name = drmGetDeviceNameFromFd2(fd);
    std::string s = name ? name : "";
    std::free(name);
    return s;
}

// The framebuffer the chosen plane scans out, read on a second (not master)
// fd of the card: it changes with every flip among the surface's buffers.
struct PlaneWatcher {
    kms::KmsDevice device;
    uint32_t plane = 0;
    explicit PlaneWatcher(const std::string& path) : device(kms::KmsDevice::open(path)) {
        const kms::Card card = device.describe(false);
        const kms::ChoiceResult result = kms::chooseOnCard(card, {});
        if (const auto* c = std::get_if<kms::DisplayChoice>(&result)) plane = card.planes[c->plane].id;
    }
    uint64_t framebuffer() const {
        const kms::DrmPtr<drmModePlane> p(drmModeGetPlane(device.fd(), plane));
        return p ? p->fb_id : 0;
    }
};

ProjectorFrame frameNumber(uint64_t n) {
    ProjectorFrame f;
    const int level = static_cast<int>(n * 37 % 256);
    f.content = cv::Mat(90, 160, CV_8UC3, cv::Scalar(level, 255 - level, 128));
    f.contentVersion = n;
    return f;
}

TEST(KmsOutput, FlipsAgainAfterTheMasterComesBack) {
    if (const auto why = noDisplay()) GTEST_SKIP() << *why;
    EventLoop loop;
    // A small mode where the card has one (virtio-gpu does): frames drawn
    // by software rendering come quicker.
    kms::DisplayRequest request;
    request.mode = kms::parseModeRequest("640x480");
    KmsOutput out(loop, request);
    if (!out.kms().up()) GTEST_SKIP() << "the display could not be set up (another DRM master?): " << out.kms().problem();
    const std::string path = deviceName(out.kms().fd());
    ASSERT_FALSE(path.empty());
    PlaneWatcher watcher(path);
    ASSERT_NE(watcher.plane, 0u);
    ASSERT_NE(drmIsMaster(watcher.device.fd()), 1);

    // A new frame every 4 ms, as a camera would give them; a script of
    // phases on the same timer. Generous limits: in the guest (llvmpipe
    // under TCG) a 1280x800 frame takes up to seconds.
    constexpr uint64_t kPhaseUsec = 60000000;
    enum class Phase { Showing, Taken, Recovering, After, Done } phase = Phase::Showing;
    uint64_t n = 0, phaseStart = loop.now(), shownAtRecovery = 0;
    int fdBefore = -1, fdAfter = -1;
    uint64_t generationBefore = 0;
    std::optional<kms::KmsDevice> other;
    std::set<uint64_t> framebuffersAfter;
    std::string failure;
    auto next = [&](Phase p, uint64_t now) {
        phase = p;
        phaseStart = now;
    };
    Source tick;
    tick = loop.addTimer(loop.now(), [&](uint64_t) {
        out.show(frameNumber(++n));
        // The clock, not the time the timer was due: a tick late behind a
        // slow frame must not make the phases' time run ahead.
        const uint64_t now = loop.now();
        const uint64_t inPhase = now - phaseStart;
        switch (phase) {
            case Phase::Showing:
                if (out.kms().framesShown() >= 3) {
                    fdBefore = out.kms().fd();
                    generationBefore = out.kms().generation();
                    // Another program takes the display: the master that was
                    // ours dropped, the next open of the card is master.
                    if (drmDropMaster(fdBefore) != 0) failure = std::string("drmDropMaster: ") + std::strerror(errno);
                    other.emplace(kms::KmsDevice::open(path));
                    if (drmIsMaster(other->fd()) != 1) failure = "a new open of " + path + " did not become master";
                    next(Phase::Taken, now);
                } else if (inPhase > kPhaseUsec) {
                    failure = "fewer than 3 frames shown in 60 s";
                }
                break;
            case Phase::Taken:
                // Held until the display has closed and opened the card
                // again at least once (a retry while the other holds on).
                if (!out.kms().up() && out.kms().generation() > generationBefore) {
                    other.reset();
                    next(Phase::Recovering, now);
                } else if (inPhase > kPhaseUsec) {
                    failure = "the display did not notice the lost master and retry within 60 s";
                }
                break;
            case Phase::Recovering:
                if (out.kms().up()) {
                    fdAfter = out.kms().fd();
                    shownAtRecovery = out.kms().framesShown();
                    next(Phase::After, now);
                } else if (inPhase > kPhaseUsec) {
                    failure = "not back within 60 s of the master being free: " + out.kms().problem();
                }
                break;
            case Phase::After:
                framebuffersAfter.insert(watcher.framebuffer());
                if (out.kms().framesShown() >= shownAtRecovery + 8 && framebuffersAfter.size() >= 2) {
                    next(Phase::Done, now);
                } else if (inPhase > kPhaseUsec) {
                    failure = "after the recovery " + std::to_string(out.kms().framesShown() - shownAtRecovery) +
                              " frames flipped in 60 s, " + std::to_string(framebuffersAfter.size()) +
                              " framebuffer(s) scanned out";
                }
                break;
            case Phase::Done: break;
        }
        if (phase == Phase::Done || !failure.empty()) {
            loop.exit(0);
            return;
        }
        tick.setTime(now + 4000);
        tick.oneshot();
    });
    loop.run();
    ASSERT_TRUE(failure.empty()) << failure;
    // The case that matters: the card opened again under the number it had.
    // Logged, not required: the kernel may hand out another number.
    std::printf("fd %d before, %d after the recovery; generation %llu -> %llu\n", fdBefore, fdAfter,
                static_cast<unsigned long long>(generationBefore),
                static_cast<unsigned long long>(out.kms().generation()));
    EXPECT_GT(out.kms().generation(), generationBefore);
    EXPECT_EQ(drmIsMaster(out.kms().fd()), 1);
    // The picture is the latest frame's, not one from before the loss.
    const cv::Mat shot = out.snapshot();
    ASSERT_FALSE(shot.empty());
    const cv::Vec3b centre = shot.at<cv::Vec3b>(shot.rows / 2, shot.cols / 2);
    const cv::Vec3b want = frameNumber(n).content.at<cv::Vec3b>(0, 0);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(centre[c], want[c], 2) << "channel " << c;
}

}  // namespace
}  // namespace keystone::daemon
#endif
