#include "vision/planar/calibration_drift.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

namespace keystone::vision {

namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

using Mat5 = Eigen::Matrix<double, 5, 5>;
using Vec5 = Eigen::Matrix<double, 5, 1>;
using Mat8 = Eigen::Matrix<double, 8, 8>;
using Vec8 = Eigen::Matrix<double, 8, 1>;

// What the per-point terms need of the pair, at one linearisation point.
struct Geometry {
    Eigen::Matrix3d R, Kinv, KinvT;
    Eigen::Vector3d t;
    std::array<Eigen::Vector3d, 8> L;  // projector lines as planes through the projector's centre: Kp^T l_p
    Eigen::Matrix<double, 3, 2> U;     // perpendicular to the baseline, camera frame
};

Eigen::Matrix<double, 3, 2> perpendicularBasis(const Eigen::Vector3d& baseline) {
    const Eigen::Vector3d b = baseline.normalized();
    const Eigen::Vector3d helper = std::abs(b.y()) < 0.9 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitX();
    Eigen::Matrix<double, 3, 2> U;
    U.col(0) = (helper - helper.dot(b) * b).normalized();
    U.col(1) = b.cross(U.col(0));
    return U;
}

Geometry geometryFor(const ProCamPair& pair, const std::array<Eigen::Vector3d, 8>& projectorLines) {
    Geometry g;
    g.R = pair.R;
    g.t = pair.t;
    g.Kinv = pair.camera.K.inverse();
    g.KinvT = g.Kinv.transpose();
    for (size_t j = 0; j < 8; ++j) g.L[j] = pair.projector.K.transpose() * projectorLines[j];
    g.U = perpendicularBasis(pair.R.transpose() * pair.t);
    return g;
}

Eigen::Vector3d inverseDepthNormal(const PlaneState& s) { return Eigen::Vector3d(s.p, s.q, 1.0) / s.w; }

// One frame's Gauss-Newton terms over (dm, dphi, ds_1, ds_2): the
// derivation is in the header. `plain` is the unweighted sum of squares.
struct FrameTerms {
    Mat8 M = Mat8::Zero();
    Vec8 g = Vec8::Zero();
    double cost = 0, plain = 0;
    long points = 0;
};

void frameTerms(const Geometry& geo, std::span<const DriftPoint> points, const Eigen::Vector3d& m, double huberPx,
                FrameTerms* out) {
    *out = FrameTerms{};
    std::array<Eigen::Vector3d, 8> a, v;
    std::array<double, 8> tl, scale;
    for (size_t j = 0; j < 8; ++j) {
        a[j] = geo.R.transpose() * geo.L[j];
        tl[j] = geo.t.dot(geo.L[j]);
        v[j] = a[j] + m * tl[j];
        const Eigen::Vector3d c = geo.KinvT * v[j];
        const double n = c.head<2>().norm();
        scale[j] = n > 0 ? 1.0 / n : 0.0;
    }
    for (const DriftPoint& p : points) {
        const size_t j = static_cast<size_t>(p.line);
        const Eigen::Vector3d r = geo.Kinv * p.point.homogeneous();
        const double k = scale[j];
        const double res = k * v[j].dot(r);
        Vec8 J;
        J.head<3>() = (k * tl[j]) * r;
        J.segment<3>(3) = k * a[j].cross(r);
        J.tail<2>() = (k * m.dot(r)) * (geo.U.transpose() * a[j]);
        const double abs = std::abs(res);
        const double w = abs <= huberPx ? 1.0 : huberPx / abs;
        out->M.selfadjointView<Eigen::Lower>().rankUpdate(J, w);
        out->g.noalias() += (w * res) * J;
        out->cost += w * res * res;
        out->plain += res * res;
        ++out->points;
    }
    out->M.triangularView<Eigen::StrictlyUpper>() = out->M.transpose();
}

// The frame's plane eliminated: the 5x5 normal matrix, gradient and cost
// left for theta. False when the plane is not determined by the points.
struct Reduced {
    Mat5 N;
    Vec5 b;
    double cost;
    Eigen::Matrix3d Ainv;
    Eigen::Matrix<double, 3, 5> B;
    Eigen::Vector3d gm;
};

bool reduce(const FrameTerms& f, Reduced* out) {
    if (f.points < 12) return false;
    const Eigen::Matrix3d A = f.M.topLeftCorner<3, 3>();
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 1e-12 * A.trace())) return false;
    out->Ainv = ldlt.solve(Eigen::Matrix3d::Identity());
    out->B = f.M.block<3, 5>(0, 3);
    out->gm = f.g.head<3>();
    out->N = f.M.bottomRightCorner<5, 5>() - out->B.transpose() * out->Ainv * out->B;
    out->b = f.g.tail<5>() - out->B.transpose() * out->Ainv * out->gm;
    out->cost = std::max(0.0, f.cost - out->gm.dot(out->Ainv * out->gm));
    return out->N.allFinite() && out->b.allFinite();
}

// theta = -N^+ b over the directions N determines, and N^+.
void solve(const Mat5& N, const Vec5& b, Vec5* theta, Mat5* inverse) {
    const Eigen::SelfAdjointEigenSolver<Mat5> eig(N);
    const auto& lambda = eig.eigenvalues();
    const double floor = 1e-10 * std::max(lambda.maxCoeff(), 1e-300);
    Eigen::Matrix<double, 5, 1> inv;
    for (int i = 0; i < 5; ++i) inv(i) = lambda(i) > floor ? 1.0 / lambda(i) : 0.0;
    *inverse = eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
    *theta = -(*inverse * b);
}

double sigmaOf(const Mat5& cov, int from, int count) {
    double v = 0;
    for (int i = from; i < from + count; ++i) v = std::max(v, cov(i, i));
    return std::sqrt(v);
}

// sigma of the shift in the camera frame: the largest axis of U C U^T.
double shiftSigma(const Mat5& cov, const Eigen::Matrix<double, 3, 2>& U) {
    const Eigen::Matrix3d c = U * cov.bottomRightCorner<2, 2>() * U.transpose();
    return std::sqrt(std::max(0.0, c.diagonal().maxCoeff()));
}

// Gauss-Newton steps on the plane alone, R and t held.
void fitPlane(const Geometry& geo, std::span<const DriftPoint> points, double huberPx, int steps, Eigen::Vector3d* m,
              FrameTerms* terms) {
    for (int k = 0; k < steps; ++k) {
        frameTerms(geo, points, *m, huberPx, terms);
        if (terms->points < 3) return;
        const Eigen::Vector3d d = terms->M.topLeftCorner<3, 3>().ldlt().solve(-terms->g.head<3>());
        if (d.allFinite()) *m += d;
    }
    frameTerms(geo, points, *m, huberPx, terms);
}

PlaneState stateFrom(const Eigen::Vector3d& m) { return {m.x() / m.z(), m.y() / m.z(), 1.0 / m.z()}; }

double poseDistance(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return (a - b).norm() / (0.5 * (a.norm() + b.norm()));
}

}  // namespace

PlaneState fitDriftPlane(const ProCamPair& pair, const std::array<Eigen::Vector3d, 8>& projectorLines,
                         std::span<const DriftPoint> points, const PlaneState& initial, double huberPx) {
    Eigen::Vector3d m = inverseDepthNormal(initial);
    FrameTerms terms;
    fitPlane(geometryFor(pair, projectorLines), points, huberPx, 8, &m, &terms);
    return stateFrom(m);
}

double driftResidualPx(const ProCamPair& pair, const std::array<Eigen::Vector3d, 8>& projectorLines,
                       std::span<const DriftPoint> points, const PlaneState& plane) {
    FrameTerms terms;
    frameTerms(geometryFor(pair, projectorLines), points, inverseDepthNormal(plane), 1e300, &terms);
    return terms.points ? std::sqrt(terms.plain / static_cast<double>(terms.points)) : 0.0;
}

ProCamPair turnCamera(const ProCamPair& pair, const Eigen::Vector3d& phi, const Eigen::Vector3d& s) {
    ProCamPair out = pair;
    const double angle = phi.norm();
    const Eigen::Matrix3d Q =
        angle > 0 ? Eigen::AngleAxisd(angle, phi / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    out.R = pair.R * Q.transpose();
    out.t = pair.t + pair.R * s;
    return out;
}

CalibrationDrift::CalibrationDrift(const ProCamPair& pair, const std::array<Eigen::Vector3d, 8>& projectorLines,
                                   DriftConfig config)
    : pair_(pair), lines_(projectorLines), config_(config) {
    config_.frameStride = std::max(1, config_.frameStride);
    config_.blockFrames = std::max(1, config_.blockFrames);
    config_.windowBlocks = std::max(1, config_.windowBlocks);
    config_.storeFrames = std::max(0, config_.storeFrames);
    config_.storePoints = std::max(12, config_.storePoints);
    config_.storeStride = std::max(1, config_.storeStride);
    Kinv_ = pair.camera.K.inverse();
    for (size_t j = 0; j < 8; ++j) L_[j] = pair.projector.K.transpose() * projectorLines[j];
    U_ = perpendicularBasis(pair.R.transpose() * pair.t);
    blocks_.assign(static_cast<size_t>(config_.windowBlocks), Block{});
    stored_.assign(static_cast<size_t>(config_.storeFrames), Stored{});
    storedPoints_.assign(static_cast<size_t>(config_.storeFrames) * static_cast<size_t>(config_.storePoints), DriftPoint{});
}

void CalibrationDrift::reset() {
    for (auto& b : blocks_) b = Block{};
    current_ = Block{};
    nextBlock_ = 0;
    for (auto& s : stored_) s = Stored{};
    sequence_ = 0;
    goodFrames_ = 0;
    framesUsed_ = 0;
}

void CalibrationDrift::add(std::span<const DriftPoint> points, const PlaneState& plane) {
    if (!config_.enabled || !(plane.w > 0)) return;
    if (goodFrames_++ % config_.frameStride != 0) return;
    const Geometry geo{pair_.R, Kinv_, Kinv_.transpose(), pair_.t, L_, U_};
    FrameTerms terms;
    frameTerms(geo, points, inverseDepthNormal(plane), config_.huberPx, &terms);
    Reduced r;
    if (!reduce(terms, &r)) return;
    current_.N += r.N;
    current_.b += r.b;
    current_.cost += r.cost;
    current_.points += terms.points;
    ++current_.frames;
    ++framesUsed_;
    ++sequence_;
    if (current_.frames >= config_.blockFrames) {
        blocks_[nextBlock_] = current_;
        nextBlock_ = (nextBlock_ + 1) % blocks_.size();
        current_ = Block{};
    }
    if (!stored_.empty() && sequence_ % static_cast<uint64_t>(config_.storeStride) == 0) store(points, plane);
}

void CalibrationDrift::store(std::span<const DriftPoint> points, const PlaneState& plane) {
    // Kept frames older than the detection window give way first: after a
    // knock the refinement should see the new geometry only.
    const uint64_t window = static_cast<uint64_t>(config_.blockFrames) * static_cast<uint64_t>(config_.windowBlocks);
    for (auto& s : stored_)
        if (s.used && sequence_ - s.sequence > window) s.used = false;
    const Eigen::Vector3d m = inverseDepthNormal(plane);
    double nearest = 1e300;
    int free = -1;
    for (size_t i = 0; i < stored_.size(); ++i) {
        if (!stored_[i].used) {
            if (free < 0) free = static_cast<int>(i);
            continue;
        }
        nearest = std::min(nearest, poseDistance(m, stored_[i].m));
    }
    if (nearest < config_.storeMinPoseChange) return;
    int slot = free;
    if (slot < 0) {
        // Full: the kept frame nearest to another kept one is the most
        // redundant; it gives way when the new pose is farther from all.
        double worst = 1e300;
        for (size_t i = 0; i < stored_.size(); ++i) {
            double own = 1e300;
            for (size_t j = 0; j < stored_.size(); ++j)
                if (j != i) own = std::min(own, poseDistance(stored_[i].m, stored_[j].m));
            if (own < worst) {
                worst = own;
                slot = static_cast<int>(i);
            }
        }
        if (!(nearest > worst)) return;
    }
    Stored& s = stored_[static_cast<size_t>(slot)];
    const size_t n = points.size(), keep = std::min(n, static_cast<size_t>(config_.storePoints));
    DriftPoint* out = storedPoints_.data() + static_cast<size_t>(slot) * static_cast<size_t>(config_.storePoints);
    // Evenly over the frame's points (they come side by side).
    for (size_t i = 0; i < keep; ++i) out[i] = points[i * n / keep];
    s = {plane, m, static_cast<int>(keep), sequence_, true};
}

DriftEstimate CalibrationDrift::estimate() const {
    DriftEstimate e;
    Mat5 N = current_.N;
    Vec5 b = current_.b;
    double cost = current_.cost;
    e.frames = current_.frames;
    e.points = current_.points;
    for (const Block& block : blocks_) {
        N += block.N;
        b += block.b;
        cost += block.cost;
        e.frames += block.frames;
        e.points += block.points;
    }
    e.enough = e.frames >= config_.minFrames;
    const long dof = e.points - 3L * e.frames - 5;
    if (e.frames == 0 || dof <= 0) return e;
    Vec5 theta;
    Mat5 inverse;
    solve(N, b, &theta, &inverse);
    const double sigma2 = std::max(cost / static_cast<double>(dof), 1e-12);
    e.residualPx = std::sqrt(sigma2);
    e.chiSquare = -theta.dot(b) / sigma2;
    e.explainedPx = std::sqrt(std::max(0.0, -theta.dot(b)) / static_cast<double>(e.points));
    e.turnDeg = theta.head<3>() * kDeg;
    e.shiftMm = (U_ * theta.tail<2>()) * 1e3;
    const Mat5 cov = sigma2 * inverse;
    e.turnSigmaDeg = sigmaOf(cov, 0, 3) * kDeg;
    e.shiftSigmaMm = shiftSigma(cov, U_) * 1e3;
    e.rotationDeg = e.turnDeg.norm();
    e.translationMm = e.shiftMm.norm();
    e.suspect = e.enough && e.chiSquare >= config_.minChiSquare &&
                (e.rotationDeg >= config_.minTurnDeg || e.translationMm >= config_.minShiftMm);
    return e;
}

int CalibrationDrift::posesKept() const {
    int n = 0;
    for (const Stored& s : stored_) n += s.used ? 1 : 0;
    return n;
}

DriftSamples CalibrationDrift::samples() const {
    DriftSamples out;
    out.pair = pair_;
    out.projectorLines = lines_;
    for (size_t i = 0; i < stored_.size(); ++i) {
        const Stored& s = stored_[i];
        if (!s.used) continue;
        out.frames.push_back({s.plane, static_cast<int>(out.points.size()), s.count});
        const DriftPoint* p = storedPoints_.data() + i * static_cast<size_t>(config_.storePoints);
        out.points.insert(out.points.end(), p, p + s.count);
    }
    return out;
}

std::optional<DriftRefinement> refineCalibration(const DriftSamples& samples, const DriftConfig& config,
                                                 std::string* why) {
    const int F = static_cast<int>(samples.frames.size());
    if (F < config.minRefineFrames) {
        char line[200];
        std::snprintf(line, sizeof line,
                      "%d wall poses kept of the %d the refinement needs; let it track while the projector is "
                      "turned and moved over the wall",
                      F, config.minRefineFrames);
        if (why) *why = line;
        return std::nullopt;
    }
    ProCamPair pair = samples.pair;
    const double baseline = pair.t.norm();
    std::vector<Eigen::Vector3d> m(static_cast<size_t>(F));
    for (int i = 0; i < F; ++i) m[static_cast<size_t>(i)] = inverseDepthNormal(samples.frames[static_cast<size_t>(i)].plane);
    auto framePoints = [&](int i) {
        const auto& f = samples.frames[static_cast<size_t>(i)];
        return std::span<const DriftPoint>(samples.points.data() + f.first, static_cast<size_t>(f.count));
    };
    std::vector<Reduced> reduced(static_cast<size_t>(F));
    std::vector<char> valid(static_cast<size_t>(F), 0);
    FrameTerms terms;
    // Each frame's plane alone, for the residual before: a few
    // Gauss-Newton steps with R, t held.
    auto fitPlanes = [&](const Geometry& geo, int steps) {
        double plain = 0;
        long points = 0;
        for (int i = 0; i < F; ++i) {
            fitPlane(geo, framePoints(i), config.huberPx, steps, &m[static_cast<size_t>(i)], &terms);
            plain += terms.plain;
            points += terms.points;
        }
        return std::make_pair(points ? std::sqrt(plain / static_cast<double>(points)) : 0.0, points);
    };
    DriftRefinement out;
    const auto before = fitPlanes(geometryFor(pair, samples.projectorLines), 4);
    out.residualBeforePx = before.first;
    out.points = before.second;
    Mat5 inverse = Mat5::Zero();
    double sigma2 = 0;
    Eigen::Matrix<double, 3, 2> U;
    for (int it = 0; it < config.refineIterations; ++it) {
        const Geometry geo = geometryFor(pair, samples.projectorLines);
        U = geo.U;
        Mat5 N = Mat5::Zero();
        Vec5 b = Vec5::Zero();
        double cost = 0;
        long points = 0;
        int used = 0;
        for (int i = 0; i < F; ++i) {
            frameTerms(geo, framePoints(i), m[static_cast<size_t>(i)], config.huberPx, &terms);
            valid[static_cast<size_t>(i)] = reduce(terms, &reduced[static_cast<size_t>(i)]);
            if (!valid[static_cast<size_t>(i)]) continue;
            const Reduced& r = reduced[static_cast<size_t>(i)];
            N += r.N;
            b += r.b;
            cost += r.cost;
            points += terms.points;
            ++used;
        }
        out.frames = used;
        Vec5 theta;
        solve(N, b, &theta, &inverse);
        sigma2 = cost / static_cast<double>(std::max(1L, points - 3L * used - 5));
        if (!theta.allFinite()) break;
        for (int i = 0; i < F; ++i) {
            if (!valid[static_cast<size_t>(i)]) continue;
            const Reduced& r = reduced[static_cast<size_t>(i)];
            m[static_cast<size_t>(i)] -= r.Ainv * (r.gm + r.B * theta);
        }
        pair = turnCamera(pair, theta.head<3>(), U * theta.tail<2>());
        if (theta.head<3>().norm() < 1e-9 && theta.tail<2>().norm() < 1e-9) break;
    }
    // The scene's scale is not observed: keep the baseline's length.
    const double scale = pair.t.norm() > 0 ? baseline / pair.t.norm() : 1.0;
    pair.t *= scale;
    for (auto& mi : m) mi /= scale;
    const auto after = fitPlanes(geometryFor(pair, samples.projectorLines), 2);
    out.residualAfterPx = after.first;
    const Mat5 cov = sigma2 * inverse;
    out.turnSigmaDeg = sigmaOf(cov, 0, 3) * kDeg;
    out.shiftSigmaMm = shiftSigma(cov, U) * 1e3;
    const Eigen::AngleAxisd turn(pair.R.transpose() * samples.pair.R);  // Exp(phi) = R'^T R
    out.turnDeg = turn.axis() * turn.angle() * kDeg;
    out.shiftMm = samples.pair.R.transpose() * (pair.t - samples.pair.t) * 1e3;
    out.pair = pair;
    if (!(out.turnSigmaDeg <= config.maxRefineTurnSigmaDeg) || !(out.shiftSigmaMm <= config.maxRefineShiftSigmaMm)) {
        char line[240];
        std::snprintf(line, sizeof line,
                      "the %d kept wall poses are too alike to fix R and t (turn uncertain by %.3f deg, shift by "
                      "%.2f mm); let it track while the projector is turned and moved over the wall",
                      out.frames, out.turnSigmaDeg, out.shiftSigmaMm);
        if (why) *why = line;
        return std::nullopt;
    }
    return out;
}

}  // namespace keystone::vision
