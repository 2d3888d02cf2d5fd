// The wall shapes, in the wall frame (x right, y down, z into the wall).
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "sim/rig.hpp"

namespace keystone::sim {

namespace {

class PlaneSurface final : public Surface {
public:
    std::optional<Eigen::Vector3d> intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const override {
        if (std::abs(dir.z()) < 1e-15) return std::nullopt;
        const double s = -origin.z() / dir.z();
        if (!(s > 0)) return std::nullopt;
        Eigen::Vector3d X = origin + s * dir;
        X.z() = 0;  // exactly on the plane, whatever the rounding
        return X;
    }
    bool isPlanar() const override { return true; }
};

// x^2 + (z + r)^2 = r^2 with the axis at (x, z) = (0, -r), on the viewer's side
// of the wall; only the half z >= -r (the far half, through the origin) is
// the surface, so a camera inside or outside the cylinder sees the concave
// side.
class CylinderSurface final : public Surface {
public:
    explicit CylinderSurface(double radius) : r_(radius) {}

    std::optional<Eigen::Vector3d> intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const override {
        const double ox = origin.x(), oz = origin.z() + r_;
        const double a = dir.x() * dir.x() + dir.z() * dir.z();
        if (a < 1e-18) return std::nullopt;  // parallel to the axis
        const double b = 2 * (ox * dir.x() + oz * dir.z());
        const double c = ox * ox + oz * oz - r_ * r_;
        const double disc = b * b - 4 * a * c;
        if (disc < 0) return std::nullopt;
        // Stable roots: q = -(b + sign(b) sqrt(disc)) / 2, s = q / a and c / q.
        const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
        double s1 = q / a, s2 = q != 0 ? c / q : s1;
        if (s1 > s2) std::swap(s1, s2);
        for (const double s : {s1, s2}) {
            if (!(s > 0)) continue;
            const Eigen::Vector3d X = origin + s * dir;
            if (X.z() >= -r_) return X;
        }
        return std::nullopt;
    }

private:
    double r_;
};

// z = A sin(kx x) sin(ky y). The surface lies in the slab |z| <= A: march the
// ray through the slab in steps short against the period to find the first
// crossing, then refine by Newton's method kept inside the bracket (falling
// back to bisection), which converges in a few steps at moderate slopes.
class HeightFieldSurface final : public Surface {
public:
    HeightFieldSurface(double amplitude, double periodX, double periodY)
        : a_(amplitude), kx_(2 * std::numbers::pi / periodX), ky_(2 * std::numbers::pi / periodY),
          step_(std::min(periodX, periodY) / 24) {}

    std::optional<Eigen::Vector3d> intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const override {
        if (std::abs(dir.z()) < 1e-12) return std::nullopt;
        if (a_ == 0) return flat_.intersect(origin, dir);
        const double sa = (-a_ - origin.z()) / dir.z(), sb = (a_ - origin.z()) / dir.z();
        double lo = std::max(std::min(sa, sb), 0.0);
        const double hi = std::max(sa, sb);
        if (!(hi > lo)) return std::nullopt;

        const double lateral = std::hypot(dir.x(), dir.y());
        const int steps = std::clamp(static_cast<int>(std::ceil((hi - lo) * lateral / step_)), 1, 4096);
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
    // Signed height of the ray above the surface at parameter s.
    double gap(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double s) const {
        const Eigen::Vector3d X = o + s * d;
        return X.z() - a_ * std::sin(kx_ * X.x()) * std::sin(ky_ * X.y());
    }

    double refine(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double lo, double hi, double flo,
                  double fhi) const {
        // Start at the secant root of the bracket: the surface is nearly
        // linear over one marching step, so Newton needs one or two steps.
        double s = fhi != flo ? lo - flo * (hi - lo) / (fhi - flo) : 0.5 * (lo + hi);
        for (int it = 0; it < 50; ++it) {
            const Eigen::Vector3d X = o + s * d;
            const double sx = std::sin(kx_ * X.x()), cx = std::cos(kx_ * X.x());
            const double sy = std::sin(ky_ * X.y()), cy = std::cos(ky_ * X.y());
            const double f = X.z() - a_ * sx * sy;
            if (std::abs(f) < 1e-10) break;  // a tenth of a nanometre
            if ((f > 0) == (flo > 0)) {
                lo = s;
                flo = f;
            } else {
                hi = s;
            }
            const double df = d.z() - a_ * (kx_ * cx * sy * d.x() + ky_ * sx * cy * d.y());
            double next = df != 0 ? s - f / df : lo - 1;
            if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
            s = next;
        }
        return s;
    }

    double a_, kx_, ky_, step_;
    PlaneSurface flat_;
};

}  // namespace

std::unique_ptr<Surface> makePlaneSurface() { return std::make_unique<PlaneSurface>(); }

std::unique_ptr<Surface> makeCylinderSurface(double radius) {
    if (!(radius > 0)) throw std::invalid_argument("cylinder radius must be positive");
    return std::make_unique<CylinderSurface>(radius);
}

std::unique_ptr<Surface> makeHeightFieldSurface(double amplitude, double periodX, double periodY) {
    if (!(amplitude >= 0) || !(periodX > 0) || !(periodY > 0))
        throw std::invalid_argument("height field needs amplitude >= 0 and positive periods");
    return std::make_unique<HeightFieldSurface>(amplitude, periodX, periodY);
}

}  // namespace keystone::sim
