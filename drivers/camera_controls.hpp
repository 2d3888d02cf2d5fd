// What the daemon asks of a camera's exposure and colour, whichever kind of
// camera it is (V4L2 or libcamera), and the one piece of arithmetic they
// share: an exposure that is a whole number of the projector's refresh
// periods.
//
// A DLP projector shows its colours one after another within each refresh
// period; a camera exposure that covers a fraction of a period catches some
// colours more than others, and the picture shows bands that move with the
// beat of the two clocks. An exposure of exactly n periods sees every
// colour n times.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace keystone::drivers {

struct CameraControls {
    // Controls to set when the camera opens, by the names v4l2-ctl prints
    // (auto_exposure, exposure_time_absolute, gain, white_balance_automatic,
    // power_line_frequency, ...), in the order given (the configuration
    // gives them in name order: auto_exposure before exposure_time_absolute,
    // as manual mode must come first). The libcamera source
    // maps the ones it has an equivalent for.
    std::vector<std::pair<std::string, int64_t>> byName;
    // Auto exposure, gain and white balance run this long after the stream
    // starts, then are locked at what they reached (so that the tracker's
    // picture does not change brightness under it); 0: never locked.
    double settleSeconds = 2.0;
    // The projector's refresh rate; exposures become whole multiples of its
    // period. 0: unknown, exposures are left as they are.
    double projectorRefreshHz = 0;
};

// An exposure that the camera can be given: `units` of the control's unit.
struct ExposureChoice {
    int64_t units = 0;
    double seconds = 0;  // units * unit
    int periods = 0;     // whole projector periods it stands for; 0: not matched
};

// The exposure nearest to `wantedSeconds` that is a whole number n >= 1 of
// projector periods (1 / refreshHz) and fits in `maxSeconds` (the frame
// period; ignored when 0), expressed in the control's units (unitSeconds,
// e.g. 100e-6 for V4L2's exposure_time_absolute, 1e-6 for libcamera's
// ExposureTime) and within [minUnits, maxUnits] on the control's step.
// With refreshHz <= 0 the wanted exposure is only put on the control's
// range and step (periods 0). The rounding to units leaves an error of at
// most half a unit against n periods.
ExposureChoice exposureForProjector(double wantedSeconds, double refreshHz, double maxSeconds, double unitSeconds,
                                    int64_t minUnits, int64_t maxUnits, int64_t stepUnits);

// v4l2-ctl's name for a control from the driver's description:
// lower case, every run of other characters than letters and digits one
// '_', none at either end ("Exposure Time, Absolute" ->
// "exposure_time_absolute").
std::string controlKey(const std::string& driverName);

}  // namespace keystone::drivers
