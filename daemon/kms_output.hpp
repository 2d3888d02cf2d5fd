// drivers::kms::KmsDisplay on the daemon's loop, as a Display: the DRM fd
// (page-flip events), a retry timer while the display is down, and a
// once-a-second look at the connector (hot-plug without udev). Only built
// with KEYSTONE_KMS.
//
// The DRM fd is followed by the display's generation, not its number: after
// a lost master the card is closed and opened again in one retry, and on a
// board with one card the new file gets the old number (daemon/device_io.hpp).
#pragma once

#ifdef KEYSTONE_HAVE_KMS

#include <cstdint>
#include <memory>
#include <string>

#include "daemon/device_io.hpp"
#include "daemon/display.hpp"
#include "daemon/event_loop.hpp"
#include "drivers/kms_display.hpp"

namespace keystone::daemon {

class KmsOutput final : public Display {
public:
    KmsOutput(EventLoop& loop, const drivers::kms::DisplayRequest& request);

    std::string describe() const override { return kms_->describe(); }
    void show(const ProjectorFrame& frame) override;
    cv::Mat snapshot() override { return kms_->snapshot(); }
    // The card's render node and what the renderer imports; none while the
    // display is down.
    drivers::ContentGpu contentGpu() const override;

    const drivers::kms::KmsDisplay& kms() const { return *kms_; }

private:
    // Follows the display's device and retry time after anything that may
    // have changed them. The display closes a device only in retry(), never
    // in the io callback, so the io source is never re-created from inside
    // itself.
    void sync();
    void armRetry();

    EventLoop& loop_;
    // What the paint callback reads: declared before the display, so it is
    // still there while the display is destroyed.
    ProjectorFrame frame_;
    uint64_t uploaded_;
    uint64_t uploadedMap_ = 0;  // the surface map version set (0: a homography)
    std::unique_ptr<drivers::kms::KmsDisplay> kms_;
    // The loop sources call into the display: destroyed before it.
    DeviceIo io_;
    Source retry_;
    Source watch_;
};

}  // namespace keystone::daemon

#endif
