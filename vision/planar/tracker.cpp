#include "vision/planar/tracker.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

#include "vision/homography.hpp"
#include "vision/region.hpp"

namespace keystone::vision {

const char* toString(TrackState s) {
    switch (s) {
    case TrackState::Searching: return "searching";
    case TrackState::Tracking: return "tracking";
    }
    return "searching";
}

namespace {

template <typename S>
class FilterCoreImpl final : public FilterCore {
public:
    FilterCoreImpl(const ProCamPair& pair, const ParticleFilterConfig& config) : pf_(pair, config) {}
    void reset(const PlaneState& s, double spread) override { pf_.reset(s, spread); }
    void predict() override { pf_.predict(); }
    FilterScore update(const EdgeMapView& edges) override { return pf_.update(edges); }
    PlaneState estimate() const override { return pf_.estimate(); }
    void resample() override { pf_.resample(); }
    void shift(const PlaneState& delta) override { pf_.shift(delta); }

private:
    ParticleFilter<S> pf_;
};

}  // namespace

std::unique_ptr<FilterCore> makeFilterCore(const ProCamPair& pair, const ParticleFilterConfig& config,
                                           FilterScalar scalar) {
    if (scalar == FilterScalar::Fixed) return std::make_unique<FilterCoreImpl<Q16>>(pair, config);
    return std::make_unique<FilterCoreImpl<float>>(pair, config);
}

double expectedFrameWidthPx(const ProCamPair& pair, double greenFramePx) {
    return greenFramePx * pair.camera.K(0, 0) / pair.projector.K(0, 0);
}

namespace {

RefineConfig refineConfigFor(const TrackerConfig& c) {
    RefineConfig r = c.refine;
    r.greenFramePx = c.greenFramePx;
    return r;
}

}  // namespace

PlanarTracker::PlanarTracker(const ProCamPair& pair, const TrackerConfig& config)
    : pair_(pair),
      config_(config),
      edges_(config.edges),
      filter_(makeFilterCore(pair, config.filter, config.scalar)),
      refiner_(pair, refineConfigFor(config)),
      broken_(pair, config.brokenFrame, config.refine.pointsPerSide),
      smoother_(config.smoothing),
      drift_(pair, refiner_.projectorLines(), config.drift) {
    edges_.setFrameWidth(expectedFrameWidthPx(pair, config.greenFramePx));
    driftPoints_.reserve(static_cast<size_t>(8 * config.refine.pointsPerSide));
}

bool PlanarTracker::brokenFrame(const RefineResult& r) {
    return r.ok && broken_.broken(refiner_.observations(), refiner_.projectorLines(), r.state);
}

bool PlanarTracker::verified(const RefineResult& r) {
    if (!(r.ok && r.fraction >= config_.minInlierFraction && r.sidesSeen >= config_.lockSides &&
          r.minSideFraction >= config_.lockSideFraction && r.rmsPx <= config_.lockRmsPx))
        return false;
    if (!brokenFrame(r)) return true;
    refusedBroken_ = true;
    return false;
}

void PlanarTracker::reset() {
    state_ = TrackState::Searching;
    badFrames_ = 0;
    smoother_.reset();
}

std::optional<PlaneState> PlanarTracker::search(const cv::Mat& bgr) {
    DetectorConfig detector = config_.detector;
    detector.bandPx = edges_.frameWidth() * edges_.scale();
    const std::vector<Detection> candidates = detectGreenFrameCandidates(
        edges_.edges(), edges_.dilated(), edges_.chroma(), edges_.scale(), detector, config_.lockCandidates);
    // Each candidate, best first, until one is what the calibration predicts.
    bool driftFed = false;
    for (const Detection& detection : candidates) {
        // Initial plane from the detected corners by the 3D recovery of Part 3.
        const double W = pair_.projector.width, H = pair_.projector.height;
        const Quad2 proj = {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(W - 0.5, -0.5), Eigen::Vector2d(W - 0.5, H - 0.5),
                            Eigen::Vector2d(-0.5, H - 0.5)};
        Quad2 cam;
        for (size_t i = 0; i < 4; ++i) cam[i] = pair_.camera.undistort(detection.corners[i]);
        const Region3D region = recoverRegion(pair_, cam, proj);
        if (!(region.plane.n.z() > 0.2) || !(region.plane.d > 0)) continue;
        const RefineResult refined = refiner_.refine(bgr, PlaneState::fromPlane(region.plane));
        if (verified(refined)) return refined.state;
        if (!driftFed && !refusedBroken_) driftFed = driftFromSearch(bgr, refined);
    }
    // No quadrangle verified: a side of the frame may be off the camera's
    // view. Three sides and the calibration fix the plane; the refinement
    // then checks the sides in view, as for a full quadrangle.
    if (config_.threeSideSearch) {
        for (const PlaneState& hypothesis :
             threeSideHypotheses(pair_, detectGreenLines(edges_.edges(), edges_.scale(), detector), config_.partial)) {
            const RefineResult refined = refiner_.refine(bgr, hypothesis);
            if (verified(refined)) return refined.state;
        }
    }
    return std::nullopt;
}

bool PlanarTracker::driftFromSearch(const cv::Mat& bgr, const RefineResult& refined) {
    // A camera turned about its x or z axis since calibration moves the
    // top and bottom sides by pixels that no plane explains: the tracker
    // never locks, and only frames seen while searching can show why. A
    // candidate the verification refused is taken when all four sides of
    // the band are found with no calibration (EdgeRefiner::locateFree),
    // each covered as a lock needs and straight, and the pair's best plane
    // through them leaves no more than a knock of a fraction of a degree
    // does (`DriftConfig::maxSearchResidualPx`), a bound that green other
    // than the frame (a poster) must meet too. Not after a candidate was
    // refused as on two surfaces, nor on such a frame.
    const DriftConfig& c = config_.drift;
    if (!c.enabled || !c.useSearchFrames || !refined.ok) return false;
    const int need = static_cast<int>(std::ceil(config_.lockSideFraction * config_.refine.pointsPerSide));
    const double freeRms = refiner_.locateFree(bgr, planeInducedHomography(pair_, refined.state.toPlane()),
                                               config_.refine.searchPx, need);
    if (!(freeRms >= 0 && freeRms <= config_.lockRmsPx)) return false;
    driftPoints_.clear();
    for (const auto& o : refiner_.lineObservations()) driftPoints_.push_back({o.point, o.line});
    const PlaneState plane = fitDriftPlane(pair_, refiner_.projectorLines(), driftPoints_, refined.state, c.huberPx);
    if (!(driftResidualPx(pair_, refiner_.projectorLines(), driftPoints_, plane) <= c.maxSearchResidualPx)) return false;
    // A frame over the wall's edge fits one wrong plane closely: it is no
    // evidence about the calibration.
    if (broken_.broken(refiner_.lineObservations(), refiner_.projectorLines(), plane)) return false;
    drift_.add(driftPoints_, plane);
    return true;
}

double PlanarTracker::jumpPx(const PlaneState& s) const {
    const Eigen::Matrix3d a = planeInducedHomography(pair_, lastState_.toPlane());
    const Eigen::Matrix3d b = planeInducedHomography(pair_, s.toPlane());
    const double W = pair_.projector.width, H = pair_.projector.height;
    double worst = 0;
    for (const Eigen::Vector2d& xp : {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(W - 0.5, -0.5),
                                      Eigen::Vector2d(W - 0.5, H - 0.5), Eigen::Vector2d(-0.5, H - 0.5)})
        worst = std::max(worst, (applyHomography(a, xp) - applyHomography(b, xp)).norm());
    return std::isfinite(worst) ? worst : 1e9;
}

void PlanarTracker::finish(const PlaneState& s, double timestamp, TrackResult* out) {
    lastState_ = s;
    const double dt = haveTimestamp_ ? timestamp - lastTimestamp_ : 0;
    out->state = TrackState::Tracking;
    out->plane = s.toPlane();
    out->H_cam_proj = planeInducedHomography(pair_, *out->plane);
    const PlaneState smooth = smoother_.filter(s, dt);
    // A plane some projector ray misses (grazing) has no correction: keep
    // showing the last good one rather than an unwarped picture.
    if (auto c = computeCorrection(pair_, smooth.toPlane(), config_.contentWidth, config_.contentHeight,
                                   config_.greenFramePx))
        lastCorrection_ = c;
    out->correction = lastCorrection_;
}

TrackResult PlanarTracker::process(const cv::Mat& bgr, double timestamp) {
    TrackResult out;
    edges_.compute(bgr);
    if (state_ == TrackState::Searching) {
        refusedBroken_ = false;
        const auto found = search(bgr);
        out.brokenFrame = refusedBroken_ && !found;
        if (found) {
            state_ = TrackState::Tracking;
            badFrames_ = 0;
            smoother_.reset();
            filter_->reset(*found, 1.0);
            finish(*found, timestamp, &out);
            out.filterScore = filter_->update(edges_.dilatedView()).best;
        }
    } else {
        filter_->predict();
        const FilterScore score = filter_->update(edges_.dilatedView());
        const PlaneState estimate = filter_->estimate();
        filter_->resample();
        const RefineResult refined = refiner_.refine(bgr, estimate, config_.refine.trackSearchPx);
        const bool banded = refined.sideGaps[1] >= 2 && refined.sideGaps[3] >= 2;
        bandedHistory_ = ((bandedHistory_ << 1) | (banded ? 1u : 0u)) & 0xffu;
        out.exposureInterference = std::popcount(bandedHistory_) >= 5;
        out.brokenFrame = brokenFrame(refined);
        const bool good = refined.ok && refined.fraction >= config_.minInlierFraction &&
                          refined.minSideFraction >= config_.trackSideFraction &&
                          jumpPx(refined.state) <= config_.maxJumpPx && !out.brokenFrame;
        out.filterScore = score.best;
        if (good) {
            // The refinement is a far sharper measurement than the edge-hit
            // likelihood: move the cloud onto it, keeping its spread.
            if (config_.shiftFilterOntoRefinement)
                filter_->shift({refined.state.p - estimate.p, refined.state.q - estimate.q, refined.state.w - estimate.w});
            out.edgePoints = refined.points;
            out.residualPx = refined.rmsPx;
            out.sidesSeen = refined.sidesSeen;
            if (config_.drift.enabled) {
                driftPoints_.clear();
                for (const auto& o : refiner_.lineObservations()) driftPoints_.push_back({o.point, o.line});
                drift_.add(driftPoints_, refined.state);
            }
        }
        if (!good || score.best < config_.lossScore) ++badFrames_;
        else badFrames_ = 0;
        if (badFrames_ >= config_.lossFrames) {
            reset();
        } else {
            finish(good ? refined.state : estimate, timestamp, &out);
        }
    }
    lastTimestamp_ = timestamp;
    haveTimestamp_ = true;
    return out;
}

}  // namespace keystone::vision
