// Where the projector image goes. The pipeline hands every output image to
// a Display and never knows which one it is.
#pragma once

#include <opencv2/core.hpp>
#include <string>

namespace keystone::drivers {
class SimSource;
}

namespace keystone::daemon {

class Display {
public:
    virtual ~Display() = default;
    virtual std::string describe() const = 0;
    // The projector image (BGR8, projector size) to show from now on.
    virtual void show(const cv::Mat& projectorImage) = 0;
};

// Shows nothing: the output image is still composed (snapshots, record).
class HeadlessDisplay final : public Display {
public:
    std::string describe() const override { return "headless"; }
    void show(const cv::Mat&) override {}
};

// The simulated projector: what it shows lights the simulated wall, so the
// simulated camera sees the daemon's own output (closed loop).
class SimProjectorDisplay final : public Display {
public:
    explicit SimProjectorDisplay(drivers::SimSource& source) : source_(source) {}
    std::string describe() const override { return "simulated projector"; }
    void show(const cv::Mat& projectorImage) override;

private:
    drivers::SimSource& source_;
};

}  // namespace keystone::daemon
