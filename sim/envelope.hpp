// The operating envelope: the cells the product promises to track over (one
// knob at a time away from a nominal hand-held session, a few combined worst
// cases) and cells beyond the promise, each run through the planar tracker
// as `keystoned --replay` runs it and scored against the simulator's truth.
#pragma once

#include <string>
#include <vector>

namespace keystone::sim {

struct EnvelopeCell {
    std::string group;     // the knob varied ("frame", "camera", ..., "combined", "outside")
    std::string label;     // what is set, for the table
    std::string scenario;  // a scenario name (sim/scenario.hpp)
    std::string effects;   // effects and geometry knobs (sim/effects.hpp)
    bool promised = true;  // inside the envelope the README promises
};

// One tracked frame of a cell, for `keystone-tool envelope --trace`.
struct EnvelopeFrame {
    int frame = 0;
    bool tracking = false;
    double cornerErrorPx = -1;  // against the truth; -1 when not tracking
    double angleErrorDeg = -1;  // of the content rectangle; -1 when not tracking
    int sidesSeen = 0;
    double residualPx = 0, filterScore = 0, ms = 0;
};

struct EnvelopeResult {
    EnvelopeCell cell;
    std::vector<EnvelopeFrame> trace;  // every frame, judged or not
    int frames = 0, judged = 0, tracked = 0;
    int greenFramePx = 0;
    double frameCameraPx = 0;   // the green frame's nominal width in camera pixels
    double lockRate = 0;        // tracked / judged
    double cornerMeanPx = 0;    // mean over tracked frames; NaN when none
    double angleMedianDeg = 0, angleP95Deg = 0;
    double aspectMedian = 0;    // fraction
    double areaMin = 0;         // worst area ratio against the best upright rectangle
    int wrongLocks = 0;         // tracked frames with a corner error above 2 px
    double msMedian = 0;        // tracker time per frame (all frames)
    bool alwaysInside = true;
    // Whether the cell meets the gates (lock >= 98%, corner <= 0.3 px mean,
    // angle <= 0.5 / 1.5 deg median / p95, aspect <= 0.5%, area >= 90%,
    // inside the projector, no wrong lock).
    bool meetsGates() const;
};

// The nominal point: the "hold" scenario (2 m, yaw 15, pitch 5, tremor) on
// the board's pair at 640x480, the default 12 px frame (7 camera pixels),
// Gaussian noise 2. `quick`: a representative subset.
std::vector<EnvelopeCell> envelopeCells(bool quick);

// Renders `frames` frames of the cell and tracks them (the first
// max(5, frames / 6) not judged: the initial search).
EnvelopeResult runEnvelopeCell(const EnvelopeCell& cell, int frames, unsigned long long seed);

}  // namespace keystone::sim
