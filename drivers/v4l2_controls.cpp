#include "drivers/v4l2_controls.hpp"
#include "drivers/v4l2_ioctl.hpp"

#include <sys/ioctl.h>

#include <cerrno>
#include <cstring>

namespace keystone::drivers {

namespace {

// exposure_time_absolute counts 100 microseconds.
constexpr double kExposureUnit = 100e-6;

}  // namespace

V4l2Controls::V4l2Controls(int fd, std::string device) : fd_(fd), device_(std::move(device)) {
    v4l2_queryctrl q{};
    q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
    while (xioctl(fd_, VIDIOC_QUERYCTRL, &q) == 0) {
        const bool usable = !(q.flags & V4L2_CTRL_FLAG_DISABLED) && q.type != V4L2_CTRL_TYPE_CTRL_CLASS;
        if (usable) {
            const std::string key = controlKey(reinterpret_cast<const char*>(q.name));
            controls_.emplace(key, q);
        }
        q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
    }
}

const v4l2_queryctrl* V4l2Controls::find(const std::string& key) const {
    const auto it = controls_.find(key);
    return it == controls_.end() ? nullptr : &it->second;
}

std::optional<int64_t> V4l2Controls::get(const std::string& key) const {
    const v4l2_queryctrl* q = find(key);
    if (!q) return std::nullopt;
    v4l2_ext_control c{};
    c.id = q->id;
    v4l2_ext_controls cs{};
    cs.which = V4L2_CTRL_WHICH_CUR_VAL;
    cs.count = 1;
    cs.controls = &c;
    if (xioctl(fd_, VIDIOC_G_EXT_CTRLS, &cs) < 0) return std::nullopt;
    return q->type == V4L2_CTRL_TYPE_INTEGER64 ? c.value64 : c.value;
}

std::string V4l2Controls::set(const std::string& key, int64_t value) {
    const v4l2_queryctrl* q = find(key);
    if (!q) return key + ": " + device_ + " has no such control";
    if (q->flags & (V4L2_CTRL_FLAG_READ_ONLY | V4L2_CTRL_FLAG_GRABBED))
        return key + ": read-only on " + device_ + " now";
    if (q->type != V4L2_CTRL_TYPE_INTEGER64 && (value < q->minimum || value > q->maximum))
        return key + ": must be between " + std::to_string(q->minimum) + " and " + std::to_string(q->maximum);
    v4l2_ext_control c{};
    c.id = q->id;
    if (q->type == V4L2_CTRL_TYPE_INTEGER64) c.value64 = value;
    else c.value = static_cast<int32_t>(value);
    v4l2_ext_controls cs{};
    cs.which = V4L2_CTRL_WHICH_CUR_VAL;
    cs.count = 1;
    cs.controls = &c;
    if (xioctl(fd_, VIDIOC_S_EXT_CTRLS, &cs) < 0)
        return "Failed to set " + key + " on " + device_ + ": " + std::strerror(errno);
    return {};
}

std::vector<std::string> V4l2Controls::keys() const {
    std::vector<std::string> out;
    for (const auto& [k, q] : controls_) out.push_back(k);
    return out;
}

V4l2CameraSettings::V4l2CameraSettings(int fd, std::string device, CameraControls wanted)
    : controls_(fd, std::move(device)), wanted_(std::move(wanted)) {}

void V4l2CameraSettings::record(const std::string& key, int64_t value) {
    const std::string problem = controls_.set(key, value);
    if (problem.empty()) set_[key] = value;
    else problems_.push_back(problem);
}

void V4l2CameraSettings::setExposure(int64_t wanted, double framePeriod) {
    const v4l2_queryctrl* q = controls_.find("exposure_time_absolute");
    if (!q) {
        problems_.push_back("exposure_time_absolute: the camera has no such control");
        return;
    }
    const ExposureChoice e =
        exposureForProjector(static_cast<double>(wanted) * kExposureUnit, wanted_.projectorRefreshHz, framePeriod,
                             kExposureUnit, q->minimum, q->maximum, q->step);
    record("exposure_time_absolute", e.units);
    exposure_ = {{"seconds", e.seconds}, {"projector_periods", e.periods}};
    if (wanted_.projectorRefreshHz > 0) exposure_["projector_refresh_hz"] = wanted_.projectorRefreshHz;
}

void V4l2CameraSettings::apply(double framePeriod) {
    for (const auto& [key, value] : wanted_.byName) {
        if (key == "exposure_time_absolute") {
            exposureFromConfig_ = true;
            setExposure(value, framePeriod);
        } else {
            record(key, value);
        }
    }
}

void V4l2CameraSettings::onFrame(double seconds, double framePeriod) {
    if (locked_ || wanted_.settleSeconds <= 0) return;
    if (firstFrame_ < 0) firstFrame_ = seconds;
    if (seconds - firstFrame_ >= wanted_.settleSeconds) lock(framePeriod);
}

void V4l2CameraSettings::lock(double framePeriod) {
    locked_ = true;
    // Exposure: what auto exposure reached, now fixed (manual mode, value 1
    // of the auto_exposure menu), on a whole number of projector periods.
    const auto ae = controls_.get("auto_exposure");
    if (ae && *ae != V4L2_EXPOSURE_MANUAL) {
        const auto reached = controls_.get("exposure_time_absolute");
        const auto gain = controls_.get("gain");
        record("auto_exposure", V4L2_EXPOSURE_MANUAL);
        if (reached && !exposureFromConfig_) setExposure(*reached, framePeriod);
        if (gain) record("gain", *gain);
    } else if (!ae && !exposureFromConfig_ && controls_.has("exposure_time_absolute") &&
               wanted_.projectorRefreshHz > 0) {
        if (const auto e = controls_.get("exposure_time_absolute")) setExposure(*e, framePeriod);
    }
    // Gain alone (cameras with autogain but no exposure menu).
    if (const auto ag = controls_.get("gain_automatic"); ag && *ag != 0) {
        const auto gain = controls_.get("gain");
        record("gain_automatic", 0);
        if (gain) record("gain", *gain);
    }
    // White balance: the temperature it settled on, kept.
    if (const auto awb = controls_.get("white_balance_automatic"); awb && *awb != 0) {
        const auto temperature = controls_.get("white_balance_temperature");
        record("white_balance_automatic", 0);
        if (temperature) record("white_balance_temperature", *temperature);
    }
}

nlohmann::json V4l2CameraSettings::report() const {
    nlohmann::json j = {{"controls", set_}, {"locked", locked_}, {"settle_s", wanted_.settleSeconds}};
    if (!exposure_.is_null()) j["exposure"] = exposure_;
    if (!problems_.empty()) j["problems"] = problems_;
    return j;
}

}  // namespace keystone::drivers
