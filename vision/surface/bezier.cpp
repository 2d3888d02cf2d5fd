// The rational Bezier map and its fit.
//
// The fit's residual vector, for N correspondences and the control net's
// nodes:
//   2N data rows      f(s_k) - t_k, target pixels;
//   regularisation    lambda (P_a - 2 P_b + P_c) and lambda_w (omega_a -
//                     2 omega_b + omega_c) for every three consecutive nodes
//                     of a net row or column (lambda = seamWeight where b sits
//                     on a seam, which is C1 there for equal cells, else
//                     smoothWeight);
//   1 gauge row       the mean log-weight (f does not change when every
//                     weight is scaled alike).
// Derivatives of f at a point with basis products b_ij, wb_ij = w_ij b_ij,
// D = sum wb_ij:  df/dP_ij = wb_ij / D,  df/domega_ij = wb_ij (P_ij - f) / D.
// The Jacobian is sparse (a data row touches the (degU+1)(degV+1) nodes of one
// cell).
//
// One patch is fitted by Eigen's Levenberg-Marquardt (control points and
// log-weights together) from the polynomial fit. Several patches take the
// single patch's weights, subdivided exactly onto the cells (its denominator
// is one polynomial over the domain), and the control points that fit best
// with them, a linear problem: the rational part carries the perspective,
// which is global, and the patches the local shape.
#include "vision/surface/bezier.hpp"

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unsupported/Eigen/LevenbergMarquardt>

namespace keystone::vision::surface {

namespace {

constexpr int kMaxDegree = 7;
// Log-weight units against pixel units in the regularisation: a change of
// 0.01 in omega costs as much as a pixel of control point.
constexpr double kOmegaScale = 100.0;

struct Smoothness {
    int a, b, c;  // consecutive nodes
    double weight;
};

std::vector<Smoothness> smoothnessTriples(const BezierLayout& l, const BezierFitOptions& o) {
    std::vector<Smoothness> out;
    const int cols = l.netCols(), rows = l.netRows();
    for (int r = 0; r < rows; ++r)
        for (int c = 1; c + 1 < cols; ++c)
            out.push_back({r * cols + c - 1, r * cols + c, r * cols + c + 1,
                           c % l.degU == 0 ? o.seamWeight : o.smoothWeight});
    for (int r = 1; r + 1 < rows; ++r)
        for (int c = 0; c < cols; ++c)
            out.push_back({(r - 1) * cols + c, r * cols + c, (r + 1) * cols + c,
                           r % l.degV == 0 ? o.seamWeight : o.smoothWeight});
    return out;
}

// Basis of one source point: the nodes it depends on and their b_ij.
struct Basis {
    int nodes[(kMaxDegree + 1) * (kMaxDegree + 1)];
    double b[(kMaxDegree + 1) * (kMaxDegree + 1)];
    int count = 0;
};

Basis basisAt(const RationalBezierMap& map, const Eigen::Vector2d& s) {
    const BezierLayout& l = map.layout();
    const RationalBezierMap::Local loc = map.locate(s);
    double bu[kMaxDegree + 1], bv[kMaxDegree + 1];
    bernstein(l.degU, loc.u, bu);
    bernstein(l.degV, loc.v, bv);
    Basis basis;
    const int first = map.firstNode(loc), cols = l.netCols();
    for (int j = 0; j <= l.degV; ++j)
        for (int i = 0; i <= l.degU; ++i) {
            basis.nodes[basis.count] = first + j * cols + i;
            basis.b[basis.count] = bu[i] * bv[j];
            ++basis.count;
        }
    return basis;
}

struct Problem {
    const std::vector<Eigen::Vector2d>* target;
    std::vector<Basis> bases;
    std::vector<Smoothness> smooth;
    int nodes = 0;

    int values() const { return static_cast<int>(2 * bases.size() + 3 * smooth.size() + 1); }
};

// Parameters: per node x, y, omega.
void toMap(const Eigen::VectorXd& x, RationalBezierMap& map) {
    for (int n = 0; n < map.layout().nodes(); ++n) {
        map.point(n) = Eigen::Vector2d(x[3 * n], x[3 * n + 1]);
        map.logWeight(n) = x[3 * n + 2];
    }
}

struct Functor : Eigen::DenseFunctor<double> {
    explicit Functor(const Problem& p) : Eigen::DenseFunctor<double>(3 * p.nodes, p.values()), problem(p) {}

    int operator()(const InputType& x, ValueType& f) const {
        f.resize(values());
        const auto& bases = problem.bases;
        for (size_t k = 0; k < bases.size(); ++k) {
            const Basis& bs = bases[k];
            double D = 0, Nx = 0, Ny = 0;
            for (int i = 0; i < bs.count; ++i) {
                const int n = bs.nodes[i];
                const double wb = std::exp(x[3 * n + 2]) * bs.b[i];
                D += wb;
                Nx += wb * x[3 * n];
                Ny += wb * x[3 * n + 1];
            }
            f[static_cast<Eigen::Index>(2 * k)] = Nx / D - (*problem.target)[k].x();
            f[static_cast<Eigen::Index>(2 * k + 1)] = Ny / D - (*problem.target)[k].y();
        }
        Eigen::Index row = static_cast<Eigen::Index>(2 * bases.size());
        for (const Smoothness& s : problem.smooth) {
            for (int c = 0; c < 3; ++c) {
                const double scale = c == 2 ? s.weight * kOmegaScale : s.weight;
                f[row++] = scale * (x[3 * s.a + c] - 2 * x[3 * s.b + c] + x[3 * s.c + c]);
            }
        }
        double mean = 0;
        for (int n = 0; n < problem.nodes; ++n) mean += x[3 * n + 2];
        f[row] = mean / problem.nodes;
        return 0;
    }

    int df(const InputType& x, JacobianType& J) const {
        J.setZero(values(), inputs());
        const auto& bases = problem.bases;
        for (size_t k = 0; k < bases.size(); ++k) {
            const Basis& bs = bases[k];
            double wb[(kMaxDegree + 1) * (kMaxDegree + 1)];
            double D = 0, Nx = 0, Ny = 0;
            for (int i = 0; i < bs.count; ++i) {
                const int n = bs.nodes[i];
                wb[i] = std::exp(x[3 * n + 2]) * bs.b[i];
                D += wb[i];
                Nx += wb[i] * x[3 * n];
                Ny += wb[i] * x[3 * n + 1];
            }
            const double fx = Nx / D, fy = Ny / D;
            const Eigen::Index rx = static_cast<Eigen::Index>(2 * k), ry = rx + 1;
            for (int i = 0; i < bs.count; ++i) {
                const int n = bs.nodes[i];
                const double g = wb[i] / D;
                J(rx, 3 * n) = g;
                J(ry, 3 * n + 1) = g;
                J(rx, 3 * n + 2) = g * (x[3 * n] - fx);
                J(ry, 3 * n + 2) = g * (x[3 * n + 1] - fy);
            }
        }
        Eigen::Index row = static_cast<Eigen::Index>(2 * bases.size());
        for (const Smoothness& s : problem.smooth) {
            for (int c = 0; c < 3; ++c, ++row) {
                const double scale = c == 2 ? s.weight * kOmegaScale : s.weight;
                J(row, 3 * s.a + c) += scale;
                J(row, 3 * s.b + c) += -2 * scale;
                J(row, 3 * s.c + c) += scale;
            }
        }
        for (int n = 0; n < problem.nodes; ++n) J(row, 3 * n + 2) = 1.0 / problem.nodes;
        return 0;
    }

    const Problem& problem;
};

// Weights held: f = sum (w_n b_n / D) P_n is linear in the control points,
// a sparse linear least squares problem with the same regularisation (the
// omega rows drop out). Returns the parameter vector with `omega`.
Eigen::VectorXd linearControlPoints(const Problem& p, const std::vector<double>& omega) {
    const int nodes = p.nodes;
    std::vector<Eigen::Triplet<double>> t;
    const int rows = static_cast<int>(p.bases.size() + p.smooth.size());
    Eigen::VectorXd bx = Eigen::VectorXd::Zero(rows), by = Eigen::VectorXd::Zero(rows);
    for (size_t k = 0; k < p.bases.size(); ++k) {
        const Basis& bs = p.bases[k];
        double wb[(kMaxDegree + 1) * (kMaxDegree + 1)], D = 0;
        for (int i = 0; i < bs.count; ++i) D += wb[i] = std::exp(omega[static_cast<size_t>(bs.nodes[i])]) * bs.b[i];
        for (int i = 0; i < bs.count; ++i) t.emplace_back(static_cast<int>(k), bs.nodes[i], wb[i] / D);
        bx[static_cast<Eigen::Index>(k)] = (*p.target)[k].x();
        by[static_cast<Eigen::Index>(k)] = (*p.target)[k].y();
    }
    int row = static_cast<int>(p.bases.size());
    for (const Smoothness& s : p.smooth) {
        // Never weaker than 1e-6, so the normal equations stay definite.
        const double w = std::max(s.weight, 1e-6);
        t.emplace_back(row, s.a, w);
        t.emplace_back(row, s.b, -2 * w);
        t.emplace_back(row, s.c, w);
        ++row;
    }
    Eigen::SparseMatrix<double> A(rows, nodes);
    A.setFromTriplets(t.begin(), t.end());
    Eigen::SparseMatrix<double> AtA = A.transpose() * A;
    for (int n = 0; n < nodes; ++n) AtA.coeffRef(n, n) += 1e-12;
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(AtA);
    if (ldlt.info() != Eigen::Success) throw std::runtime_error("rational Bezier fit: singular linear start");
    const Eigen::VectorXd px = ldlt.solve(A.transpose() * bx), py = ldlt.solve(A.transpose() * by);
    Eigen::VectorXd x = Eigen::VectorXd::Zero(3 * nodes);
    for (int n = 0; n < nodes; ++n) {
        x[3 * n] = px[n];
        x[3 * n + 1] = py[n];
        x[3 * n + 2] = omega[static_cast<size_t>(n)];
    }
    return x;
}

}  // namespace

void bernstein(int n, double t, double* b) {
    if (n < 0 || n > kMaxDegree) throw std::invalid_argument("Bernstein degree must be 0..7");
    // b_i = C(n, i) t^i (1 - t)^(n - i), valid for t outside [0, 1] too.
    const double s = 1 - t;
    double tp[kMaxDegree + 1], sp[kMaxDegree + 1];
    tp[0] = sp[0] = 1;
    for (int i = 1; i <= n; ++i) {
        tp[i] = tp[i - 1] * t;
        sp[i] = sp[i - 1] * s;
    }
    double binom = 1;
    for (int i = 0; i <= n; ++i) {
        b[i] = binom * tp[i] * sp[n - i];
        binom = binom * (n - i) / (i + 1);
    }
}

RationalBezierMap::RationalBezierMap(const BezierLayout& layout)
    : layout_(layout),
      points_(static_cast<size_t>(layout.nodes()), Eigen::Vector2d::Zero()),
      logWeights_(static_cast<size_t>(layout.nodes()), 0.0) {
    if (layout.degU < 1 || layout.degU > kMaxDegree || layout.degV < 1 || layout.degV > kMaxDegree)
        throw std::invalid_argument("rational Bezier degree must be 1..7");
    if (layout.cellsX < 1 || layout.cellsY < 1) throw std::invalid_argument("rational Bezier needs at least one cell");
    if (!(layout.domain.width > 0) || !(layout.domain.height > 0))
        throw std::invalid_argument("rational Bezier domain must have a positive size");
}

RationalBezierMap::Local RationalBezierMap::locate(const Eigen::Vector2d& s) const {
    const double gx = (s.x() - layout_.domain.x) / layout_.domain.width * layout_.cellsX;
    const double gy = (s.y() - layout_.domain.y) / layout_.domain.height * layout_.cellsY;
    Local l;
    l.cellX = std::clamp(static_cast<int>(std::floor(gx)), 0, layout_.cellsX - 1);
    l.cellY = std::clamp(static_cast<int>(std::floor(gy)), 0, layout_.cellsY - 1);
    l.u = gx - l.cellX;
    l.v = gy - l.cellY;
    return l;
}

Eigen::Vector2d RationalBezierMap::operator()(const Eigen::Vector2d& source) const {
    const Local loc = locate(source);
    double bu[kMaxDegree + 1], bv[kMaxDegree + 1];
    bernstein(layout_.degU, loc.u, bu);
    bernstein(layout_.degV, loc.v, bv);
    const int first = firstNode(loc), cols = layout_.netCols();
    double D = 0;
    Eigen::Vector2d N = Eigen::Vector2d::Zero();
    for (int j = 0; j <= layout_.degV; ++j)
        for (int i = 0; i <= layout_.degU; ++i) {
            const size_t n = static_cast<size_t>(first + j * cols + i);
            const double wb = std::exp(logWeights_[n]) * bu[i] * bv[j];
            D += wb;
            N += wb * points_[n];
        }
    return N / D;
}

namespace {

// The denominator sum_ij w_ij B_i(u) B_j(v) of a map at a source point.
double denominator(const RationalBezierMap& map, const Eigen::Vector2d& s) {
    const Basis bs = basisAt(map, s);
    double D = 0;
    for (int i = 0; i < bs.count; ++i) D += std::exp(map.logWeight(bs.nodes[i])) * bs.b[i];
    return D;
}

// The single patch's denominator, a polynomial of degree (degU, degV) over
// the whole domain, is again one of that degree on every cell: its Bernstein
// coefficients there are the composite net's weights, found exactly by
// interpolating it at (degU + 1) x (degV + 1) points per cell (the cells
// agree on their shared edges, where both restrict to the same curve).
std::vector<double> subdividedLogWeights(const RationalBezierMap& single, const RationalBezierMap& composite) {
    const BezierLayout& l = composite.layout();
    std::vector<Eigen::Triplet<double>> t;
    std::vector<double> rhs;
    int row = 0;
    for (int cy = 0; cy < l.cellsY; ++cy)
        for (int cx = 0; cx < l.cellsX; ++cx)
            for (int j = 0; j <= l.degV; ++j)
                for (int i = 0; i <= l.degU; ++i) {
                    // Inset from the cell's edges so each sample locates in its own cell.
                    const double u = (cx + (0.02 + 0.96 * i / l.degU)) / l.cellsX;
                    const double v = (cy + (0.02 + 0.96 * j / l.degV)) / l.cellsY;
                    const Eigen::Vector2d s(l.domain.x + u * l.domain.width, l.domain.y + v * l.domain.height);
                    const Basis bs = basisAt(composite, s);
                    for (int k = 0; k < bs.count; ++k) t.emplace_back(row, bs.nodes[k], bs.b[k]);
                    rhs.push_back(denominator(single, s));
                    ++row;
                }
    Eigen::SparseMatrix<double> A(row, l.nodes());
    A.setFromTriplets(t.begin(), t.end());
    Eigen::SparseMatrix<double> AtA = A.transpose() * A;
    for (int n = 0; n < l.nodes(); ++n) AtA.coeffRef(n, n) += 1e-12;
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(AtA);
    const Eigen::VectorXd w = ldlt.solve(A.transpose() * Eigen::Map<const Eigen::VectorXd>(rhs.data(), row));
    std::vector<double> omega(static_cast<size_t>(l.nodes()));
    for (int n = 0; n < l.nodes(); ++n) omega[static_cast<size_t>(n)] = std::log(std::max(w[n], 1e-6));
    return omega;
}

Problem makeProblem(const std::vector<Eigen::Vector2d>& source, const std::vector<Eigen::Vector2d>& target,
                    const RationalBezierMap& map, const BezierFitOptions& options) {
    Problem p;
    p.target = &target;
    p.nodes = map.layout().nodes();
    p.smooth = smoothnessTriples(map.layout(), options);
    p.bases.reserve(source.size());
    for (const auto& s : source) p.bases.push_back(basisAt(map, s));
    return p;
}

void measure(BezierFit& fit, const std::vector<Eigen::Vector2d>& source, const std::vector<Eigen::Vector2d>& target) {
    double sum = 0;
    fit.maxPx = 0;
    for (size_t k = 0; k < source.size(); ++k) {
        const double e = (fit.map(source[k]) - target[k]).norm();
        sum += e * e;
        fit.maxPx = std::max(fit.maxPx, e);
    }
    fit.rmsPx = std::sqrt(sum / static_cast<double>(source.size()));
}

void checkInput(const std::vector<Eigen::Vector2d>& source, const std::vector<Eigen::Vector2d>& target,
                const BezierLayout& layout) {
    if (source.size() != target.size()) throw std::invalid_argument("rational Bezier fit: source and target sizes differ");
    const size_t need = static_cast<size_t>((layout.degU + 1) * (layout.degV + 1));
    if (source.size() < need)
        throw std::invalid_argument("rational Bezier fit: " + std::to_string(source.size()) +
                                    " correspondences, the degree needs at least " + std::to_string(need));
}

// One patch: Levenberg-Marquardt from the polynomial (unit weight) fit.
BezierFit fitSingle(const std::vector<Eigen::Vector2d>& source, const std::vector<Eigen::Vector2d>& target,
                    BezierLayout layout, const BezierFitOptions& options) {
    layout.cellsX = layout.cellsY = 1;
    BezierFit fit;
    fit.map = RationalBezierMap(layout);
    const Problem p = makeProblem(source, target, fit.map, options);
    Eigen::VectorXd x = linearControlPoints(p, std::vector<double>(static_cast<size_t>(p.nodes), 0.0));
    if (options.maxIterations > 0) {
        Functor functor(p);
        Eigen::LevenbergMarquardt<Functor> lm(functor);
        lm.setMaxfev(options.maxIterations * 2);
        lm.setXtol(1e-10);
        lm.setFtol(1e-10);
        lm.minimize(x);
        fit.iterations = static_cast<int>(lm.iterations());
    }
    toMap(x, fit.map);
    measure(fit, source, target);
    return fit;
}

// Several patches: the single patch's weights, subdivided exactly, and the
// control points that fit best with them (linear).
BezierFit fitComposite(const std::vector<Eigen::Vector2d>& source, const std::vector<Eigen::Vector2d>& target,
                       const BezierLayout& layout, const BezierFitOptions& options, const BezierFit& single) {
    BezierFit fit;
    fit.map = RationalBezierMap(layout);
    fit.iterations = single.iterations;
    const Problem p = makeProblem(source, target, fit.map, options);
    toMap(linearControlPoints(p, subdividedLogWeights(single.map, fit.map)), fit.map);
    measure(fit, source, target);
    return fit;
}

}  // namespace

BezierFit fitRationalBezier(const std::vector<Eigen::Vector2d>& source, const std::vector<Eigen::Vector2d>& target,
                            const BezierLayout& layout, const BezierFitOptions& options) {
    checkInput(source, target, layout);
    BezierFit single = fitSingle(source, target, layout, options);
    if (layout.cellsX == 1 && layout.cellsY == 1) return single;
    return fitComposite(source, target, layout, options, single);
}

BezierFit fitRationalBezierWithDenominator(const std::vector<Eigen::Vector2d>& source,
                                           const std::vector<Eigen::Vector2d>& target, const BezierLayout& layout,
                                           const RationalBezierMap& denominatorOf, const BezierFitOptions& options) {
    checkInput(source, target, layout);
    BezierFit fit;
    fit.map = RationalBezierMap(layout);
    const Problem p = makeProblem(source, target, fit.map, options);
    toMap(linearControlPoints(p, subdividedLogWeights(denominatorOf, fit.map)), fit.map);
    measure(fit, source, target);
    return fit;
}

BezierFit fitRationalBezierAuto(const std::vector<Eigen::Vector2d>& source, const std::vector<Eigen::Vector2d>& target,
                                const BezierFitOptions& options) {
    if (source.empty()) throw std::invalid_argument("rational Bezier fit: no correspondences");
    Eigen::Vector2d lo = source[0], hi = source[0];
    for (const auto& s : source) {
        lo = lo.cwiseMin(s);
        hi = hi.cwiseMax(s);
    }
    BezierLayout layout;
    // Half a pixel of margin: the extreme points fall inside the outer cells.
    layout.domain = cv::Rect2d(lo.x() - 0.5, lo.y() - 0.5, hi.x() - lo.x() + 1, hi.y() - lo.y() + 1);
    layout.degU = layout.degV = options.degree;
    checkInput(source, target, layout);
    // Every layout up to maxCells (each a linear solve past the single
    // patch), judged by the residual at the points it was not fitted to:
    // fitted to two correspondences in three, measured at the third, so that
    // more cells win only where they follow the surface, not the detector's
    // noise. The fewest cells within minGain of the lowest held-out RMS (or
    // under the target) are then fitted to all the points.
    std::vector<Eigen::Vector2d> fitS, fitT, heldS, heldT;
    for (size_t k = 0; k < source.size(); ++k) {
        (k % 3 == 1 ? heldS : fitS).push_back(source[k]);
        (k % 3 == 1 ? heldT : fitT).push_back(target[k]);
    }
    const auto heldOutRms = [&](const RationalBezierMap& map) {
        double sum = 0;
        for (size_t k = 0; k < heldS.size(); ++k) sum += (map(heldS[k]) - heldT[k]).squaredNorm();
        return std::sqrt(sum / std::max<size_t>(heldS.size(), 1));
    };
    const BezierFit single = fitSingle(source, target, layout, options);
    std::vector<std::pair<BezierLayout, double>> tried{{layout, heldOutRms(fitSingle(fitS, fitT, layout, options).map)}};
    for (int cells = 2; cells <= options.maxCells && single.rmsPx > options.targetRmsPx; ++cells) {
        // Cells as square as the domain allows.
        layout.cellsX = cells;
        layout.cellsY = std::max(1, static_cast<int>(std::lround(cells * layout.domain.height / layout.domain.width)));
        if (fitS.size() < static_cast<size_t>(layout.cellsX * layout.cellsY * options.minPointsPerCell)) break;
        tried.emplace_back(layout, heldOutRms(fitComposite(fitS, fitT, layout, options, single).map));
    }
    double lowest = tried[0].second;
    for (const auto& t : tried) lowest = std::min(lowest, t.second);
    const double accept = std::max(options.targetRmsPx, lowest * (1 + options.minGain));
    size_t chosen = 0;
    while (chosen + 1 < tried.size() && tried[chosen].second > accept) ++chosen;
    if (chosen == 0) return single;
    BezierFit best = fitComposite(source, target, tried[chosen].first, options, single);
    return best;
}

}  // namespace keystone::vision::surface
