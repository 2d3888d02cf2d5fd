#include "drivers/camera_controls.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>

namespace keystone::drivers {

namespace {

int64_t onStep(double units, int64_t minUnits, int64_t maxUnits, int64_t step) {
    step = std::max<int64_t>(1, step);
    const double k = std::round((units - static_cast<double>(minUnits)) / static_cast<double>(step));
    const int64_t v = minUnits + static_cast<int64_t>(k) * step;
    return std::clamp(v, minUnits, maxUnits);
}

}  // namespace

ExposureChoice exposureForProjector(double wantedSeconds, double refreshHz, double maxSeconds, double unitSeconds,
                                    int64_t minUnits, int64_t maxUnits, int64_t stepUnits) {
    ExposureChoice c;
    if (!(unitSeconds > 0) || maxUnits < minUnits) return c;
    if (!(refreshHz > 0)) {
        c.units = onStep(wantedSeconds / unitSeconds, minUnits, maxUnits, stepUnits);
        c.seconds = static_cast<double>(c.units) * unitSeconds;
        return c;
    }
    const double period = 1.0 / refreshHz;
    // Whole periods that the control and the frame period allow.
    int64_t most = static_cast<int64_t>(std::floor(static_cast<double>(maxUnits) * unitSeconds / period + 1e-9));
    if (maxSeconds > 0) most = std::min(most, static_cast<int64_t>(std::floor(maxSeconds / period + 1e-9)));
    const int64_t least =
        std::max<int64_t>(1, static_cast<int64_t>(std::ceil(static_cast<double>(minUnits) * unitSeconds / period - 1e-9)));
    if (most < least) {
        // Not one whole period fits (a camera faster than the projector):
        // the nearest the control has, unmatched.
        return exposureForProjector(wantedSeconds, 0, maxSeconds, unitSeconds, minUnits, maxUnits, stepUnits);
    }
    const int64_t n = std::clamp<int64_t>(std::llround(wantedSeconds / period), least, most);
    c.units = onStep(static_cast<double>(n) * period / unitSeconds, minUnits, maxUnits, stepUnits);
    c.seconds = static_cast<double>(c.units) * unitSeconds;
    c.periods = static_cast<int>(n);
    return c;
}

std::string controlKey(const std::string& driverName) {
    std::string out;
    bool gap = false;
    for (const char ch : driverName) {
        const auto u = static_cast<unsigned char>(ch);
        if (std::isalnum(u)) {
            if (gap && !out.empty()) out += '_';
            out += static_cast<char>(std::tolower(u));
            gap = false;
        } else {
            gap = true;
        }
    }
    return out;
}

}  // namespace keystone::drivers
