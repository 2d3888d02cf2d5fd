// The curtain: vertical folds z_w = A sin(k x), a ruled surface. A ray is
// marched through the slab |z| <= A in steps short against the period to find
// its first crossing, which Newton's method, kept inside the bracket, refines.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "sim/checkerboard_capture.hpp"

namespace keystone::sim {

namespace {

class CurtainSurface final : public Surface {
public:
    CurtainSurface(double amplitude, double period)
        : a_(amplitude), k_(2 * std::numbers::pi / period), step_(period / 32) {}

    std::optional<Eigen::Vector3d> intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const override {
        if (std::abs(dir.z()) < 1e-12) return std::nullopt;
        const double sa = (-a_ - origin.z()) / dir.z(), sb = (a_ - origin.z()) / dir.z();
        double lo = std::max(std::min(sa, sb), 0.0);
        const double hi = std::max(sa, sb);
        if (!(hi >= lo)) return std::nullopt;
        if (a_ == 0) {
            if (!(hi > 0)) return std::nullopt;
            Eigen::Vector3d X = origin + hi * dir;
            X.z() = 0;
            return X;
        }
        const int steps = std::clamp(static_cast<int>(std::ceil((hi - lo) * std::abs(dir.x()) / step_)), 1, 4096);
        const double ds = (hi - lo) / steps;
        double flo = gap(origin, dir, lo);
        if (flo == 0) return origin + lo * dir;
        for (int i = 1; i <= steps; ++i) {
            const double s = i == steps ? hi : lo + i * ds;
            const double f = gap(origin, dir, s);
            if ((f > 0) != (flo > 0) || f == 0) return origin + refine(origin, dir, lo, s, flo, f) * dir;
            lo = s;
            flo = f;
        }
        return std::nullopt;
    }

private:
    double gap(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double s) const {
        const Eigen::Vector3d X = o + s * d;
        return X.z() - a_ * std::sin(k_ * X.x());
    }

    double refine(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double lo, double hi, double flo,
                  double fhi) const {
        double s = fhi != flo ? lo - flo * (hi - lo) / (fhi - flo) : 0.5 * (lo + hi);
        for (int it = 0; it < 60; ++it) {
            const Eigen::Vector3d X = o + s * d;
            const double f = X.z() - a_ * std::sin(k_ * X.x());
            if (std::abs(f) < 1e-11) break;
            if ((f > 0) == (flo > 0)) {
                lo = s;
                flo = f;
            } else {
                hi = s;
            }
            const double df = d.z() - a_ * k_ * std::cos(k_ * X.x()) * d.x();
            double next = df != 0 ? s - f / df : lo - 1;
            if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
            s = next;
        }
        return s;
    }

    double a_, k_, step_;
};

}  // namespace

std::unique_ptr<Surface> makeCurtainSurface(double amplitude, double period) {
    if (!(amplitude >= 0) || !(period > 0)) throw std::invalid_argument("curtain needs amplitude >= 0 and a positive period");
    return std::make_unique<CurtainSurface>(amplitude, period);
}

}  // namespace keystone::sim
