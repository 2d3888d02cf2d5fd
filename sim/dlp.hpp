// The projector's light as a DLP pico projector makes it: one micromirror
// array lit by red, green and blue LEDs one after another (a colour cycle of
// a few hundred Hz), a black level from the light the mirrors scatter when
// off, and LED primaries that are saturated but not pure.
//
// Every field is modelled as lit evenly for its share of the cycle (the
// binary bit-planes within a field flicker far faster than any exposure and
// average out), with the field's LED driven 1 / duty times as bright as a
// continuous source, so an exposure of whole cycles sees the picture's
// ordinary brightness and a short one sees only the fields it overlaps.
#pragma once

#include <opencv2/core.hpp>

namespace keystone::sim {

struct DlpSequence {
    bool enabled = false;
    double cycleHz = 120.0;     // colour cycles per second (R, G, B fields once each)
    double driftHz = 0.0;       // beat against the camera: the projector's clock runs at cycleHz + driftHz
    double phase = 0.0;         // where the cycle stands at time 0, cycles (0..1)
    // Shares of the cycle, in the order red, green, blue; the rest of the
    // cycle (if they sum below 1) is dark.
    double redDuty = 0.30, greenDuty = 0.40, blueDuty = 0.30;
};

struct ProjectorLight {
    // Full-on to full-off ratio; 0: ideal (no black level). The black level
    // 1 / contrast lights the whole projector image.
    double contrast = 0;
    // BGR light each primary emits, columns the B, G, R fields: the identity
    // is pure primaries. A green LED that is not pure leaks into R and B.
    cv::Matx33f primaries = cv::Matx33f::eye();
};

// The projector light an exposure over [t0, t1] (seconds) sees, per field
// (B, G, R), relative to a continuous source: 1 for whole cycles (or with the
// sequence disabled). t1 == t0 samples the instant.
cv::Vec3f dlpFieldWeights(const DlpSequence& dlp, double t0, double t1);

// Primaries with the green LED leaking `leak` of its light into red and blue.
cv::Matx33f impureGreenPrimaries(double leak);

}  // namespace keystone::sim
