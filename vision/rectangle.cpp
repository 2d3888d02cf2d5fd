#include "vision/rectangle.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "vision/homography.hpp"

namespace keystone::vision {

PlaneFrame PlaneFrame::upright(const Plane& plane) {
    const Eigen::Vector3d n = plane.n.normalized();
    PlaneFrame f;
    f.origin = n * plane.d;  // the plane point nearest the camera centre
    // The camera's x axis with its normal component removed. For the walls a
    // projector faces, n is near the optical axis and this is well defined;
    // only a plane seen exactly edge-on along x degenerates, and then the
    // camera's y axis gives the vertical instead.
    Eigen::Vector3d right = Eigen::Vector3d::UnitX() - n.x() * n;
    if (right.norm() > 1e-9) {
        f.right = right.normalized();
        f.down = n.cross(f.right);
    } else {
        f.down = (Eigen::Vector3d::UnitY() - n.y() * n).normalized();
        f.right = f.down.cross(n);
    }
    return f;
}

Eigen::Vector2d PlaneFrame::toPlane(const Eigen::Vector3d& X) const {
    const Eigen::Vector3d v = X - origin;
    return {v.dot(right), v.dot(down)};
}

// The programme. Unknowns: centre (u, v) and height s (width a s, a the
// aspect). The rectangle's corners are (u + ex a s / 2, v + ey s / 2) with
// ex, ey = +-1. Each quad edge is a half-plane m . x <= c (m the outward
// normal). For s >= 0 the four corner constraints of one edge reduce to the
// one for the corner furthest along m:
//   m . (u, v) + s (a |m_x| + |m_y|) / 2 <= c,
// so the 16 constraints are exactly equivalent to 4. Maximising s over a
// bounded polyhedron attains the optimum at a vertex; with s > 0 there a
// vertex is where three of the four constraints are active. Enumerating the
// four triples (3x3 solves) and keeping the feasible one with the largest s
// solves the LP exactly. When the optimum is not unique (a wide rectangle
// between two parallel edges can slide along them), the optimal centres form
// a segment whose ends are optimal vertices: its midpoint is returned, so
// the rectangle sits centred in the room it has.
std::optional<Quad2> largestInscribedRectangle(const Quad2& quad, double aspect) {
    if (!(aspect > 0) || !std::isfinite(aspect)) return std::nullopt;
    for (const auto& p : quad)
        if (!p.allFinite()) return std::nullopt;

    // Convexity: the four turns have one sign. Scale-free tolerance.
    double scale = 0;
    for (size_t i = 0; i < 4; ++i) scale = std::max(scale, (quad[(i + 1) % 4] - quad[i]).squaredNorm());
    if (!(scale > 0)) return std::nullopt;
    double turn[4];
    for (size_t i = 0; i < 4; ++i) {
        const Eigen::Vector2d e0 = quad[(i + 1) % 4] - quad[i];
        const Eigen::Vector2d e1 = quad[(i + 2) % 4] - quad[(i + 1) % 4];
        turn[i] = e0.x() * e1.y() - e0.y() * e1.x();
    }
    const double sign = turn[0] > 0 ? 1.0 : -1.0;
    for (double c : turn)
        if (!(c * sign > 1e-12 * scale)) return std::nullopt;

    // Rows (m_x, m_y, (a |m_x| + |m_y|) / 2) and right-hand sides c. For edge
    // e = q1 - q0 the interior is on the side of sign * cross(e, x - q0) >= 0,
    // i.e. m = sign * (e_y, -e_x) points outwards.
    Eigen::Matrix<double, 4, 3> A;
    Eigen::Vector4d b;
    for (size_t i = 0; i < 4; ++i) {
        const Eigen::Vector2d e = quad[(i + 1) % 4] - quad[i];
        Eigen::Vector2d m = sign * Eigen::Vector2d(e.y(), -e.x());
        m.normalize();
        const auto r = static_cast<Eigen::Index>(i);
        A.row(r) << m.x(), m.y(), (aspect * std::abs(m.x()) + std::abs(m.y())) / 2;
        b(r) = m.dot(quad[i]);
    }

    Eigen::Vector3d vertices[4];
    int count = 0;
    double best = 0;
    const double tol = 1e-12 * std::sqrt(scale);
    for (int skip = 0; skip < 4; ++skip) {
        Eigen::Matrix3d M;
        Eigen::Vector3d c;
        for (int k = 0, r = 0; k < 4; ++k) {
            if (k == skip) continue;
            M.row(r) = A.row(k);
            c(r) = b(k);
            ++r;
        }
        Eigen::FullPivLU<Eigen::Matrix3d> lu(M);
        if (!lu.isInvertible()) continue;
        const Eigen::Vector3d x = lu.solve(c);
        if (!(x.z() > 0) || A.row(skip).dot(x) > b(skip) + tol) continue;
        vertices[count++] = x;
        best = std::max(best, x.z());
    }
    if (count == 0 || !(best > 0)) return std::nullopt;

    // Among the optimal vertices, the two furthest apart bound the segment
    // of optimal centres (a single point when the optimum is unique).
    Eigen::Vector3d lo = vertices[0], hi = vertices[0];
    double span = -1;
    for (int i = 0; i < count; ++i) {
        if (vertices[i].z() < best * (1 - 1e-12)) continue;
        for (int j = 0; j < count; ++j) {
            if (vertices[j].z() < best * (1 - 1e-12)) continue;
            const double dist = (vertices[i] - vertices[j]).squaredNorm();
            if (dist > span) {
                span = dist;
                lo = vertices[i];
                hi = vertices[j];
            }
        }
    }
    const Eigen::Vector2d centre = (lo.head<2>() + hi.head<2>()) / 2;
    const double hw = aspect * best / 2, hh = best / 2;
    return Quad2{Eigen::Vector2d(centre.x() - hw, centre.y() - hh), Eigen::Vector2d(centre.x() + hw, centre.y() - hh),
                 Eigen::Vector2d(centre.x() + hw, centre.y() + hh), Eigen::Vector2d(centre.x() - hw, centre.y() + hh)};
}

namespace {

// The homography taking the unit square (0,0), (1,0), (1,1), (0,1) to the
// quad q0..q3 in closed form (Heckbert). With H = [a b c; d e f; g h 1],
// (0,0) -> q0 gives c, f; the other three corners give g, h from the 2x2
// system
//   g (q1 - q2) + h (q3 - q2) = q0 - q1 + q2 - q3   (componentwise),
// and then a = q1x - q0x + g q1x, b = q3x - q0x + h q3x (likewise d, e).
// Used instead of the general DLT on the per-frame path: no SVD, no heap.
Eigen::Matrix3d squareToQuad(const Quad2& q) {
    const Eigen::Vector2d s = q[0] - q[1] + q[2] - q[3];
    const Eigen::Vector2d d1 = q[1] - q[2], d2 = q[3] - q[2];
    const double den = d1.x() * d2.y() - d2.x() * d1.y();
    const double g = (s.x() * d2.y() - d2.x() * s.y()) / den;
    const double h = (d1.x() * s.y() - s.x() * d1.y()) / den;
    Eigen::Matrix3d H;
    H << q[1].x() - q[0].x() + g * q[1].x(), q[3].x() - q[0].x() + h * q[3].x(), q[0].x(),
        q[1].y() - q[0].y() + g * q[1].y(), q[3].y() - q[0].y() + h * q[3].y(), q[0].y(), g, h, 1;
    return H;
}

}  // namespace

std::optional<Correction> computeCorrection(const ProCamPair& pair, const Plane& plane, int contentWidth,
                                            int contentHeight, double marginPx) {
    if (contentWidth <= 0 || contentHeight <= 0) return std::nullopt;
    const double W = pair.projector.width, H = pair.projector.height;
    const double m = marginPx;
    const Quad2 inner{Eigen::Vector2d(-0.5 + m, -0.5 + m), Eigen::Vector2d(W - 0.5 - m, -0.5 + m),
                      Eigen::Vector2d(W - 0.5 - m, H - 0.5 - m), Eigen::Vector2d(-0.5 + m, H - 0.5 - m)};
    const PlaneFrame frame = PlaneFrame::upright(plane);

    Quad2 onPlane;
    for (size_t i = 0; i < 4; ++i) {
        Eigen::Vector3d X;
        if (!pair.castProjectorRay(inner[i], plane, &X)) return std::nullopt;
        onPlane[i] = frame.toPlane(X);
    }
    const auto rect = largestInscribedRectangle(onPlane, static_cast<double>(contentWidth) / contentHeight);
    if (!rect) return std::nullopt;

    Correction out;
    for (size_t i = 0; i < 4; ++i) {
        out.wallRect[i] = frame.toCamera((*rect)[i]);
        out.projRect[i] = pair.projectToProjector(out.wallRect[i]);
    }
    out.area = ((*rect)[1] - (*rect)[0]).norm() * ((*rect)[3] - (*rect)[0]).norm();

    // Content pixel (x, y) -> unit square ((x + 0.5) / W_c, (y + 0.5) / H_c)
    // -> projRect: the content's outer corners land on the rectangle's.
    Eigen::Matrix3d contentToSquare;
    contentToSquare << 1.0 / contentWidth, 0, 0.5 / contentWidth, 0, 1.0 / contentHeight, 0.5 / contentHeight, 0, 0,
        1;
    out.prewarp = normaliseHomography(squareToQuad(out.projRect) * contentToSquare);
    return out;
}

}  // namespace keystone::vision
