// The green frame's sides located without the calibration (for the
// calibration check: vision/planar/calibration_drift.hpp).
//
// The refinement of refine.cpp searches for the band around where a plane
// of the pair puts it, and fits that plane. When the pair no longer holds
// (the camera knocked by a fraction of a degree about its x or z axis), no
// plane puts all four sides where they are: the fit follows the two sides
// it can and the final pass, two pixels around it, no longer finds the
// others. Here the frame's image is a free homography H_cam_proj: its eight
// parameters are the four sides' lines, whatever plane or pair made them,
// so a side is found where it is. In normalised camera coordinates
// (x_n = (x - c) / f, which keeps the parameters' scales alike) the
// homography is updated as H' = (I + D) H with D's eight entries other than
// the last, and each point's residual is its distance to its side's image
// l = H'^-T l_p, in camera pixels.
#include <Eigen/Dense>
#include <cmath>

#include "vision/planar/refine.hpp"

namespace keystone::vision {

bool EdgeRefiner::fitHomography(Eigen::Matrix3d* H_cam_proj, int iterations) const {
    if (observations_.size() < 16) return false;
    const double f = pair_.camera.K(0, 0), cx = pair_.camera.K(0, 2), cy = pair_.camera.K(1, 2);
    Eigen::Matrix3d T;
    T << 1 / f, 0, -cx / f, 0, 1 / f, -cy / f, 0, 0, 1;
    Eigen::Matrix3d Hn = T * *H_cam_proj;
    Hn /= Hn.norm();
    using Vec8 = Eigen::Matrix<double, 8, 1>;
    using Mat8 = Eigen::Matrix<double, 8, 8>;
    auto lines = [&](const Eigen::Matrix3d& H, std::array<Eigen::Vector3d, 8>* out) {
        const Eigen::Matrix3d Hinv_t = H.inverse().transpose();
        for (size_t i = 0; i < 8; ++i) {
            (*out)[i] = Hinv_t * sideLines_[i];
            (*out)[i] /= (*out)[i].head<2>().norm();
        }
    };
    constexpr double kH = 1e-6;
    for (int it = 0; it < iterations; ++it) {
        std::array<Eigen::Vector3d, 8> at, plus[8], minus[8];
        lines(Hn, &at);
        for (int j = 0; j < 8; ++j) {
            Eigen::Matrix3d D = Eigen::Matrix3d::Zero();
            D(j / 3, j % 3) = kH;
            lines((Eigen::Matrix3d::Identity() + D) * Hn, &plus[j]);
            lines((Eigen::Matrix3d::Identity() - D) * Hn, &minus[j]);
        }
        Mat8 A = Mat8::Zero();
        Vec8 g = Vec8::Zero();
        for (const auto& o : observations_) {
            const size_t l = static_cast<size_t>(o.line);
            const Eigen::Vector3d x = T * o.point.homogeneous();
            const double r = f * at[l].dot(x);
            Vec8 row;
            for (int j = 0; j < 8; ++j) row(j) = f * (plus[j][l].dot(x) - minus[j][l].dot(x)) / (2 * kH);
            const double a = std::abs(r);
            const double w = a <= config_.huberPx ? 1.0 : config_.huberPx / a;
            A.selfadjointView<Eigen::Lower>().rankUpdate(row, w);
            g.noalias() += (w * r) * row;
        }
        A.triangularView<Eigen::StrictlyUpper>() = A.transpose();
        A.diagonal() *= 1.0 + 1e-9;
        const Vec8 delta = A.ldlt().solve(-g);
        if (!delta.allFinite()) return false;
        Eigen::Matrix3d D = Eigen::Matrix3d::Zero();
        for (int j = 0; j < 8; ++j) D(j / 3, j % 3) = delta(j);
        Hn = (Eigen::Matrix3d::Identity() + D) * Hn;
        Hn /= Hn.norm();
        if (delta.lpNorm<Eigen::Infinity>() < 1e-9) break;
    }
    if (!Hn.allFinite()) return false;
    *H_cam_proj = T.inverse() * Hn;
    return true;
}

double EdgeRefiner::locateFree(const cv::Mat& bgr, const Eigen::Matrix3d& H_cam_proj, double searchPx, int minPerSide) {
    lineObservations_.clear();
    Eigen::Matrix3d H = H_cam_proj;
    if (observe(bgr, H, searchPx) < 16) return -1;
    rejectOffLine();
    if (!fitHomography(&H, config_.iterations)) return -1;
    if (observe(bgr, H, config_.finalSearchPx) < 16) return -1;
    rejectOffLine();
    std::array<int, 4> perSide{};
    for (const auto& o : observations_) ++perSide[static_cast<size_t>(o.side)];
    for (int n : perSide)
        if (n < minPerSide) return -1;
    if (!fitHomography(&H, config_.iterations)) return -1;
    std::array<Eigen::Vector3d, 8> lines;
    const Eigen::Matrix3d Hinv_t = H.inverse().transpose();
    for (size_t i = 0; i < 8; ++i) {
        lines[i] = Hinv_t * sideLines_[i];
        lines[i] /= lines[i].head<2>().norm();
    }
    double sum = 0;
    for (const auto& o : observations_) {
        const double r = lines[static_cast<size_t>(o.line)].dot(o.point.homogeneous());
        sum += r * r;
    }
    lineObservations_ = observations_;
    return std::sqrt(sum / static_cast<double>(observations_.size()));
}

}  // namespace keystone::vision
