// Rational Bezier maps of the plane (seed 001, section 3.3), and their fit to
// point correspondences by non-linear least squares.
//
// A map f: source pixels -> target pixels over a source rectangle `domain`,
// made of cellsX x cellsY tensor-product patches of degree (degU, degV) that
// share their boundary control points (so f is continuous across the seams).
// The control net has (cellsX degU + 1) x (cellsY degV + 1) nodes, each with a
// point P_ij (target pixels) and a weight w_ij = exp(omega_ij) > 0. In the
// cell holding the source point, with local coordinates (u, v),
//
//   f(u, v) = sum_ij w_ij B_i(u) B_j(v) P_ij / sum_ij w_ij B_i(u) B_j(v),
//
// B the Bernstein polynomials. Why rational: with degree >= 1 this family
// holds every homography exactly (a linear denominator is a bilinear one
// with weights linear in i, j), so a flat wall seen in perspective costs the
// fit nothing, and the polynomial part takes the curvature. Positive weights
// keep the denominator away from zero over the domain (no poles). Outside
// the domain the outer patches extrapolate (the same formula, u outside
// [0, 1]).
#pragma once

#include <Eigen/Core>
#include <opencv2/core/types.hpp>
#include <vector>

namespace keystone::vision::surface {

struct BezierLayout {
    cv::Rect2d domain;  // source rectangle the cells divide
    int degU = 3, degV = 3;
    int cellsX = 1, cellsY = 1;

    int netCols() const { return cellsX * degU + 1; }
    int netRows() const { return cellsY * degV + 1; }
    int nodes() const { return netCols() * netRows(); }
};

class RationalBezierMap {
public:
    RationalBezierMap() = default;
    // Control points zero, weights one.
    explicit RationalBezierMap(const BezierLayout& layout);

    const BezierLayout& layout() const { return layout_; }
    bool empty() const { return points_.empty(); }

    // Node (col, row) of the net, row-major.
    Eigen::Vector2d& point(int node) { return points_[static_cast<size_t>(node)]; }
    const Eigen::Vector2d& point(int node) const { return points_[static_cast<size_t>(node)]; }
    double& logWeight(int node) { return logWeights_[static_cast<size_t>(node)]; }
    double logWeight(int node) const { return logWeights_[static_cast<size_t>(node)]; }

    Eigen::Vector2d operator()(const Eigen::Vector2d& source) const;

    // The cell of a source point and its local coordinates there (outside the
    // domain: the nearest cell, u or v outside [0, 1]).
    struct Local {
        int cellX = 0, cellY = 0;
        double u = 0, v = 0;
    };
    Local locate(const Eigen::Vector2d& source) const;
    // First net node (col, row) of a cell.
    int firstNode(const Local& l) const { return l.cellY * layout_.degV * layout_.netCols() + l.cellX * layout_.degU; }

private:
    BezierLayout layout_;
    std::vector<Eigen::Vector2d> points_;
    std::vector<double> logWeights_;
};

// Bernstein polynomials of degree n at t (any t), into b[0..n]; n <= 7.
void bernstein(int n, double t, double* b);

struct BezierFitOptions {
    int degree = 3;
    // Cells across tried by fitRationalBezierAuto: 1, 2, ... up to this (and
    // as many down as keep them square).
    int maxCells = 10;
    // The fewest cells whose RMS is below this (target pixels), or within
    // minGain of the lowest RMS of all the layouts tried.
    double targetRmsPx = 0.05;
    double minGain = 0.15;
    // Fewest correspondences per cell for a layout to be tried.
    int minPointsPerCell = 6;
    // Regularisation, in target pixels per unit of the second difference of
    // the control net: weak everywhere (it fixes the nodes of cells with few
    // points), strong across seams (it pulls the patches towards C1).
    double smoothWeight = 1e-3;
    double seamWeight = 0.02;
    int maxIterations = 60;
};

struct BezierFit {
    RationalBezierMap map;
    double rmsPx = 0;  // over the correspondences, target pixels
    double maxPx = 0;
    int iterations = 0;  // Levenberg-Marquardt iterations
};

// Fits target ~ map(source) for one layout. One patch: a linear
// least-squares start with unit weights, then Eigen's Levenberg-Marquardt on
// the geometric residuals, control points and log-weights together. Several
// patches: that single patch's weights subdivided exactly onto the cells,
// and the control points that fit best with them (linear). Throws
// std::invalid_argument on mismatched or too few correspondences.
BezierFit fitRationalBezier(const std::vector<Eigen::Vector2d>& source, const std::vector<Eigen::Vector2d>& target,
                            const BezierLayout& layout, const BezierFitOptions& options = {});

// The control points of `layout` that fit the correspondences best (linear)
// with the denominator of `denominatorOf` as it is over layout.domain (its
// weights there, exact: a denominator is one polynomial over its map's
// domain, and layout.domain lies inside it, where it stays positive).
BezierFit fitRationalBezierWithDenominator(const std::vector<Eigen::Vector2d>& source,
                                           const std::vector<Eigen::Vector2d>& target, const BezierLayout& layout,
                                           const RationalBezierMap& denominatorOf, const BezierFitOptions& options = {});

// Tries one patch, then 2x2, 3x3, ... cells over the bounding box of the
// source points, each fitted to two correspondences in three and measured
// at the third, and keeps the fewest cells that meet the options' RMS or come
// within minGain of the best layout's held-out residual (the piecewise fit,
// chosen by the residual), fitted to all the points.
BezierFit fitRationalBezierAuto(const std::vector<Eigen::Vector2d>& source, const std::vector<Eigen::Vector2d>& target,
                                const BezierFitOptions& options = {});

}  // namespace keystone::vision::surface
