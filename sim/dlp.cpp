#include "sim/dlp.hpp"

#include <algorithm>
#include <cmath>

namespace keystone::sim {

namespace {

// Time a field of the cycle is lit in [0, u] cycles, for a field occupying
// [start, start + duty) of each cycle: whole cycles plus the partial one.
double litCycles(double u, double start, double duty) {
    const double whole = std::floor(u);
    const double frac = u - whole;
    return whole * duty + std::clamp(frac - start, 0.0, duty);
}

}  // namespace

cv::Vec3f dlpFieldWeights(const DlpSequence& dlp, double t0, double t1) {
    if (!dlp.enabled) return {1, 1, 1};
    const double rate = dlp.cycleHz + dlp.driftHz;
    const double u0 = t0 * rate + dlp.phase, u1 = t1 * rate + dlp.phase;
    // Fields in time order red, green, blue; the result is in B, G, R order.
    const double duty[3] = {dlp.redDuty, dlp.greenDuty, dlp.blueDuty};
    double start[3] = {0, dlp.redDuty, dlp.redDuty + dlp.greenDuty};
    double w[3];
    for (int f = 0; f < 3; ++f) {
        if (!(duty[f] > 0)) {
            w[f] = 0;
            continue;
        }
        if (u1 - u0 < 1e-12) {
            // An instant: the field is lit or not, at 1 / duty brightness.
            const double frac = u0 - std::floor(u0);
            w[f] = (frac >= start[f] && frac < start[f] + duty[f]) ? 1.0 / duty[f] : 0.0;
        } else {
            w[f] = (litCycles(u1, start[f], duty[f]) - litCycles(u0, start[f], duty[f])) / ((u1 - u0) * duty[f]);
        }
    }
    return {static_cast<float>(w[2]), static_cast<float>(w[1]), static_cast<float>(w[0])};
}

cv::Matx33f impureGreenPrimaries(double leak) {
    cv::Matx33f m = cv::Matx33f::eye();
    m(0, 1) = static_cast<float>(leak);  // green field -> blue light
    m(2, 1) = static_cast<float>(leak);  // green field -> red light
    return m;
}

}  // namespace keystone::sim
