// The dense Levenberg-Marquardt loop both projector-camera solves use
// (vision/procam_solve.cpp's bundle adjustment of the card poses,
// vision/graycode_solve.cpp's joint refinement of the board poses): some
// hundreds to thousands of residuals, under a hundred unknowns, so a
// forward-difference Jacobian and dense normal equations are enough.
//
// The parameters are whatever `State` the caller keeps (a vector, or
// rotations updated multiplicatively); `apply(s, d)` moves `s` by the
// increment `d` (an Eigen::VectorXd of `size` unknowns), `residuals(s)`
// gives the residual vector, `step(s, j)` the finite-difference step of
// unknown j at `s`. It stops after `iterations` steps, when no damping
// lowers the cost, or when a step gains less than `minGain` of the cost.
// Pure, header-only (a template over the caller's types).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>

namespace keystone::vision {

struct LevenbergMarquardtOptions {
    int iterations = 30;
    double minGain = 1e-10;
    double lambda = 1e-3;  // initial damping, relative to the normal matrix's diagonal
};

template <class State, class Residuals, class Apply, class Step>
State levenbergMarquardt(State s, Eigen::Index size, const Residuals& residuals, const Apply& apply,
                         const Step& step, const LevenbergMarquardtOptions& options) {
    Eigen::VectorXd r = residuals(s);
    double cost = r.squaredNorm(), lambda = options.lambda;
    for (int it = 0; it < options.iterations; ++it) {
        Eigen::MatrixXd J(r.size(), size);
        for (Eigen::Index j = 0; j < size; ++j) {
            const double h = step(s, j);
            Eigen::VectorXd d = Eigen::VectorXd::Zero(size);
            d[j] = h;
            J.col(j) = (residuals(apply(s, d)) - r) / h;
        }
        const Eigen::MatrixXd A = J.transpose() * J;
        const Eigen::VectorXd g = J.transpose() * r;
        bool improved = false;
        for (int tries = 0; tries < 8 && !improved; ++tries) {
            Eigen::MatrixXd M = A;
            M.diagonal() += lambda * A.diagonal().cwiseMax(1e-12);
            const Eigen::VectorXd delta = M.ldlt().solve(-g);
            if (!delta.allFinite()) {
                lambda *= 10;
                continue;
            }
            State next = apply(s, delta);
            const Eigen::VectorXd rn = residuals(next);
            const double c = rn.squaredNorm();
            if (c < cost) {
                const double gain = (cost - c) / cost;
                s = std::move(next);
                r = rn;
                cost = c;
                lambda = std::max(1e-9, lambda / 4);
                improved = true;
                if (gain < options.minGain) return s;
            } else {
                lambda *= 10;
            }
        }
        if (!improved) break;
    }
    return s;
}

}  // namespace keystone::vision
