// A V4L2 device's controls by the names v4l2-ctl prints, and the camera
// settings the daemon applies with them: the configured controls at open,
// then auto exposure, gain and white balance locked once they have settled,
// the exposure a whole number of projector periods.
#pragma once

#include <cstdint>
#include <linux/videodev2.h>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "drivers/camera_controls.hpp"

namespace keystone::drivers {

class V4l2Controls {
public:
    // Enumerates the device's controls (VIDIOC_QUERYCTRL, NEXT_CTRL).
    V4l2Controls(int fd, std::string device);

    bool has(const std::string& key) const { return controls_.count(key) != 0; }
    const v4l2_queryctrl* find(const std::string& key) const;
    std::optional<int64_t> get(const std::string& key) const;
    // Sets one control (VIDIOC_S_EXT_CTRLS). Returns an empty string, or
    // what went wrong: "gain: must be between 0 and 255", "Failed to set
    // gain on /dev/video0: Device or resource busy".
    std::string set(const std::string& key, int64_t value);
    std::vector<std::string> keys() const;

private:
    int fd_;
    std::string device_;
    std::map<std::string, v4l2_queryctrl> controls_;
};

// The settings of one open camera and what became of them, for `status`.
class V4l2CameraSettings {
public:
    V4l2CameraSettings(int fd, std::string device, CameraControls wanted);

    // At stream start: the configured controls, in order; an exposure given
    // in the configuration is put on a whole number of projector periods.
    // framePeriod: seconds per frame, the exposure's ceiling.
    void apply(double framePeriod);
    // Called with each frame's time; locks exposure, gain and white balance
    // once settleSeconds have passed since the first frame.
    void onFrame(double seconds, double framePeriod);
    bool locked() const { return locked_; }
    nlohmann::json report() const;

private:
    void lock(double framePeriod);
    void setExposure(int64_t wanted, double framePeriod);
    void record(const std::string& key, int64_t value);

    V4l2Controls controls_;
    CameraControls wanted_;
    double firstFrame_ = -1;
    bool locked_ = false;
    bool exposureFromConfig_ = false;
    nlohmann::json set_ = nlohmann::json::object();
    nlohmann::json exposure_;
    std::vector<std::string> problems_;
};

}  // namespace keystone::drivers
