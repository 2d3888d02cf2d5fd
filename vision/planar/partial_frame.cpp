#include "vision/planar/partial_frame.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "vision/homography.hpp"

namespace keystone::vision {

namespace {

struct SideLine {
    int side;                              // top, right, bottom, left
    std::vector<Eigen::Vector2d> points;   // on the detected line, undistorted camera px
};

// Outer sides of the projector image as lines a u + b v + c = 0.
std::array<Eigen::Vector3d, 4> projectorSides(const ProCamPair& pair) {
    const double W = pair.projector.width, H = pair.projector.height;
    return {Eigen::Vector3d(0, 1, 0.5), Eigen::Vector3d(1, 0, -(W - 0.5)), Eigen::Vector3d(0, 1, -(H - 0.5)),
            Eigen::Vector3d(1, 0, 0.5)};
}

std::array<Eigen::Vector2d, 4> projectorCorners(const ProCamPair& pair) {
    const double W = pair.projector.width, H = pair.projector.height;
    return {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(W - 0.5, -0.5), Eigen::Vector2d(W - 0.5, H - 0.5),
            Eigen::Vector2d(-0.5, H - 0.5)};
}

bool inImage(const CameraModel& cam, const Eigen::Vector2d& x) {
    return x.x() >= 0 && x.y() >= 0 && x.x() <= cam.width - 1 && x.y() <= cam.height - 1;
}

// Sum of squared distances of each side's points to the image of that side
// under the plane; the residuals into `r` when given.
double cost(const ProCamPair& pair, const std::array<Eigen::Vector3d, 4>& sides, const std::vector<SideLine>& lines,
            const PlaneState& s, std::vector<double>* r) {
    const Eigen::Matrix3d Hinv_t = planeInducedHomography(pair, s.toPlane()).inverse().transpose();
    double sum = 0;
    if (r) r->clear();
    for (const SideLine& l : lines) {
        Eigen::Vector3d lc = Hinv_t * sides[static_cast<size_t>(l.side)];
        lc /= lc.head<2>().norm();
        for (const auto& x : l.points) {
            const double d = lc.dot(x.homogeneous());
            sum += d * d;
            if (r) r->push_back(d);
        }
    }
    return sum;
}

// Levenberg-Marquardt on (p, q, w) from `s`; returns the rms residual, px.
double fitPlane(const ProCamPair& pair, const std::array<Eigen::Vector3d, 4>& sides, const std::vector<SideLine>& lines,
                PlaneState* s) {
    std::vector<double> r0, rp, rm;
    double lambda = 1e-3;
    double current = cost(pair, sides, lines, *s, &r0);
    for (int it = 0; it < 30; ++it) {
        const size_t n = r0.size();
        Eigen::MatrixXd J(n, 3);
        const double steps[3] = {1e-5, 1e-5, 1e-5 * s->w};
        for (int j = 0; j < 3; ++j) {
            PlaneState a = *s, b = *s;
            (j == 0 ? a.p : j == 1 ? a.q : a.w) += steps[j];
            (j == 0 ? b.p : j == 1 ? b.q : b.w) -= steps[j];
            cost(pair, sides, lines, a, &rp);
            cost(pair, sides, lines, b, &rm);
            for (size_t i = 0; i < n; ++i) J(static_cast<Eigen::Index>(i), j) = (rp[i] - rm[i]) / (2 * steps[j]);
        }
        const Eigen::VectorXd r = Eigen::Map<const Eigen::VectorXd>(r0.data(), static_cast<Eigen::Index>(n));
        const Eigen::Matrix3d A = J.transpose() * J;
        const Eigen::Vector3d g = J.transpose() * r;
        bool improved = false;
        for (int tries = 0; tries < 8 && !improved; ++tries) {
            Eigen::Matrix3d D = A;
            D.diagonal() *= 1 + lambda;
            const Eigen::Vector3d delta = D.ldlt().solve(-g);
            if (!delta.allFinite()) return INFINITY;
            PlaneState t{s->p + delta(0), s->q + delta(1), s->w + delta(2)};
            if (!(t.w > 0)) {
                lambda *= 10;
                continue;
            }
            const double c = cost(pair, sides, lines, t, nullptr);
            if (c < current) {
                *s = t;
                current = cost(pair, sides, lines, *s, &r0);
                lambda = std::max(1e-7, lambda / 10);
                improved = true;
            } else {
                lambda *= 10;
            }
        }
        if (!improved) break;
    }
    return r0.empty() ? INFINITY : std::sqrt(current / static_cast<double>(r0.size()));
}

}  // namespace

std::vector<PlaneState> threeSideHypotheses(const ProCamPair& pair, const std::vector<GreenLine>& lines,
                                            const PartialFrameConfig& config) {
    const auto sides = projectorSides(pair);
    const auto corners = projectorCorners(pair);
    const CameraModel& cam = pair.camera;
    // Priors: planes square to the projector's axis at a near, a typical
    // and a far distance.
    const Eigen::Vector3d axis = pair.R.transpose() * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d centre = pair.projectorCentre();
    struct Fit {
        PlaneState state;
        double rms;
    };
    std::vector<Fit> fits;
    for (const double distance : {0.8, 2.0, 4.0}) {
        Plane prior;
        prior.n = axis.z() > 0 ? axis : Eigen::Vector3d(-axis);
        prior.d = prior.n.dot(centre) + distance;
        const PlaneState start = PlaneState::fromPlane(prior);
        const Eigen::Matrix3d H = planeInducedHomography(pair, prior);
        // Per side, up to two detected lines near its predicted image (the
        // band's outer and inner edges), with their points along the
        // predicted side's extent.
        std::array<std::vector<SideLine>, 4> matched;
        for (int side = 0; side < 4; ++side) {
            const Eigen::Vector2d a = cam.distort(applyHomography(H, corners[static_cast<size_t>(side)]));
            const Eigen::Vector2d b = cam.distort(applyHomography(H, corners[static_cast<size_t>((side + 1) % 4)]));
            const Eigen::Vector2d dir = (b - a).normalized();
            std::vector<std::pair<double, SideLine>> near;
            for (const GreenLine& l : lines) {
                const Eigen::Vector2d ld(-l.n.y(), l.n.x());
                const double angle = std::acos(std::min(1.0, std::abs(ld.dot(dir)))) * 180 / std::numbers::pi;
                const double da = std::abs(l.n.dot(a) - l.rho), db = std::abs(l.n.dot(b) - l.rho);
                if (angle > config.maxAngleDeg || std::max(da, db) > config.maxOffsetPx) continue;
                // Points of the line between the feet of a and b, in view.
                SideLine s{side, {}};
                const Eigen::Vector2d foot = l.n * l.rho;
                const double ta = ld.dot(a - foot), tb = ld.dot(b - foot);
                const double lo = std::min(ta, tb), hi = std::max(ta, tb);
                for (double t = lo; t <= hi; t += 4.0) {
                    const Eigen::Vector2d x = foot + t * ld;
                    if (inImage(cam, x)) s.points.push_back(cam.undistort(x));
                }
                if (s.points.size() < 8) continue;
                near.emplace_back(-l.support, std::move(s));
            }
            std::sort(near.begin(), near.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
            for (size_t k = 0; k < near.size() && k < 2; ++k) matched[static_cast<size_t>(side)].push_back(std::move(near[k].second));
        }
        // Each choice of three sides, each with each of its lines.
        for (int missing = 0; missing < 4; ++missing) {
            std::array<int, 3> use{};
            for (int k = 0, i = 0; k < 4; ++k)
                if (k != missing) use[static_cast<size_t>(i++)] = k;
            const auto& m0 = matched[static_cast<size_t>(use[0])];
            const auto& m1 = matched[static_cast<size_t>(use[1])];
            const auto& m2 = matched[static_cast<size_t>(use[2])];
            for (const auto& l0 : m0)
                for (const auto& l1 : m1)
                    for (const auto& l2 : m2) {
                        PlaneState s = start;
                        const double rms = fitPlane(pair, sides, {l0, l1, l2}, &s);
                        if (rms <= config.maxResidualPx && s.toPlane().n.z() > 0.2) fits.push_back({s, rms});
                    }
        }
    }
    std::sort(fits.begin(), fits.end(), [](const Fit& a, const Fit& b) { return a.rms < b.rms; });
    std::vector<PlaneState> out;
    for (const Fit& f : fits) {
        // Skip near-duplicates (the same lines from another prior).
        const bool twin = std::any_of(out.begin(), out.end(), [&](const PlaneState& o) {
            return std::abs(o.p - f.state.p) < 0.01 && std::abs(o.q - f.state.q) < 0.01 &&
                   std::abs(o.w - f.state.w) < 0.01 * o.w;
        });
        if (twin) continue;
        out.push_back(f.state);
        if (static_cast<int>(out.size()) >= config.maxHypotheses) break;
    }
    return out;
}

}  // namespace keystone::vision
