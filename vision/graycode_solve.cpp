#include "vision/graycode_solve.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>

#include "vision/camera_calibration.hpp"
#include "vision/levenberg_marquardt.hpp"

namespace keystone::vision {

std::optional<GrayCodeView> grayCodeView(const std::vector<cv::Mat>& frames, const CameraModel& camera,
                                         const BoardSpec& board, const GrayCodeOptions& code) {
    if (frames.empty()) return std::nullopt;
    const auto found = findBoardCorners(frames[0], board.inner);
    if (!found) return std::nullopt;
    GrayCodeView view;
    for (const cv::Point2f& p : found->corners) view.camera.emplace_back(p.x, p.y);
    const ProjectorCoordinates coords = decodeGrayCode(frames, code);
    view.projector = cornersInProjector(coords, camera, view.camera, board.inner);
    return view;
}

namespace {

bool heldOutCorner(int index, size_t view, int every) {
    return every > 0 && (7 * index + static_cast<int>(view)) % every == 0;
}

Eigen::Matrix3d rotation(const Eigen::Vector3d& w) {
    const double a = w.norm();
    if (a < 1e-15) return Eigen::Matrix3d::Identity();
    return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

Eigen::Vector3d rotationVector(const Eigen::Matrix3d& R) {
    const Eigen::AngleAxisd aa(R);
    return aa.angle() * aa.axis();
}

Eigen::Matrix3d toEigen3(const cv::Mat& m) {
    Eigen::Matrix3d e;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) e(i, j) = m.at<double>(i, j);
    return e;
}

cv::Mat toCv(const Eigen::Matrix3d& e) {
    cv::Mat m(3, 3, CV_64F);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) m.at<double>(i, j) = e(i, j);
    return m;
}

// A corner the fit uses: view, index, and whether its projector side counts.
struct Used {
    size_t view;
    size_t index;
    bool projector;
};

// The unknowns of the joint refinement: fx fy cx cy, the pair's rotation
// vector and t, then each view's board pose (rotation vector, t; board ->
// camera).
struct Joint {
    const CameraModel& camera;
    const std::vector<Eigen::Vector3d>& object;
    const std::vector<GrayCodeView>& views;
    const std::vector<Used>& used;

    Eigen::VectorXd residuals(const Eigen::VectorXd& p) const {
        Eigen::Matrix3d Kp;
        Kp << p[0], 0, p[2], 0, p[1], p[3], 0, 0, 1;
        const Eigen::Matrix3d R = rotation(p.segment<3>(4));
        const Eigen::Vector3d t = p.segment<3>(7);
        std::vector<Eigen::Matrix3d> Rb(views.size());
        for (size_t v = 0; v < views.size(); ++v) Rb[v] = rotation(p.segment<3>(10 + 6 * static_cast<long>(v)));
        long count = 0;
        for (const Used& u : used) count += u.projector ? 4 : 2;
        Eigen::VectorXd r(count);
        long i = 0;
        for (const Used& u : used) {
            const Eigen::Vector3d Xc = Rb[u.view] * object[u.index] + p.segment<3>(13 + 6 * static_cast<long>(u.view));
            r.segment<2>(i) = camera.project(Xc) - views[u.view].camera[u.index];
            i += 2;
            if (u.projector) {
                const Eigen::Vector3d q = Kp * (R * Xc + t);
                r.segment<2>(i) = q.head<2>() / q.z() - *views[u.view].projector[u.index];
                i += 2;
            }
        }
        return r;
    }

    // Some thousand residuals, under a hundred unknowns
    // (vision/levenberg_marquardt.hpp).
    Eigen::VectorXd refine(const Eigen::VectorXd& p, int iterations) const {
        LevenbergMarquardtOptions o;
        o.iterations = iterations;
        o.minGain = 1e-12;
        return levenbergMarquardt(
            p, p.size(), [this](const Eigen::VectorXd& q) { return residuals(q); },
            [](const Eigen::VectorXd& q, const Eigen::VectorXd& d) -> Eigen::VectorXd { return q + d; },
            [](const Eigen::VectorXd& q, Eigen::Index j) { return j < 4 ? 1e-4 * std::max(1.0, std::abs(q[j])) : 1e-7; },
            o);
    }
};

struct Fit {
    ProCamPair pair;
    std::vector<Eigen::Matrix3d> boardR;  // per view, board -> camera
    std::vector<Eigen::Vector3d> boardT;
    int points = 0;
    double projectorRms = 0, stereoRms = 0, fitRms = 0;
};

// Steps 1-3 over the views, leaving out of the projector side the corners
// `skip` says.
template <class Skip>
std::optional<Fit> fit(const CameraModel& camera, int pw, int ph, const BoardSpec& board,
                       const std::vector<GrayCodeView>& views, const GrayCodeSolveOptions& o, Skip skip,
                       std::string* why) {
    const std::vector<cv::Point3f> object = boardObjectPoints(board.inner, board.squareMetres);
    std::vector<std::vector<cv::Point3f>> obj;
    std::vector<std::vector<cv::Point2f>> cam, proj;
    std::vector<size_t> viewOf;
    Fit f;
    for (size_t v = 0; v < views.size(); ++v) {
        std::vector<cv::Point3f> ov;
        std::vector<cv::Point2f> cv_, pv;
        for (size_t k = 0; k < object.size(); ++k) {
            if (!views[v].projector[k] || skip(static_cast<int>(k), v)) continue;
            ov.push_back(object[k]);
            cv_.emplace_back(static_cast<float>(views[v].camera[k].x()), static_cast<float>(views[v].camera[k].y()));
            pv.emplace_back(static_cast<float>(views[v].projector[k]->x()), static_cast<float>(views[v].projector[k]->y()));
        }
        if (static_cast<int>(ov.size()) < o.minCorners) continue;
        f.points += static_cast<int>(ov.size());
        obj.push_back(std::move(ov));
        cam.push_back(std::move(cv_));
        proj.push_back(std::move(pv));
        viewOf.push_back(v);
    }
    if (obj.size() < 3) {
        *why = "fewer than 3 board poses with " + std::to_string(o.minCorners) + " decoded corners";
        return std::nullopt;
    }
    cv::Mat Kp = cv::Mat::eye(3, 3, CV_64F), Dp = cv::Mat::zeros(1, 5, CV_64F);
    std::vector<cv::Mat> rv, tv;
    const int flags = cv::CALIB_ZERO_TANGENT_DIST | cv::CALIB_FIX_K1 | cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3;
    try {
        f.projectorRms = cv::calibrateCamera(obj, proj, cv::Size(pw, ph), Kp, Dp, rv, tv, flags);
        const cv::Mat Kc = toCv(camera.K);
        const auto& d = camera.distortion;
        cv::Mat Dc = (cv::Mat_<double>(1, 5) << d.k1, d.k2, d.p1, d.p2, d.k3);
        cv::Mat R, T, E, F;
        f.stereoRms = cv::stereoCalibrate(obj, cam, proj, Kc, Dc, Kp, Dp, cv::Size(camera.width, camera.height), R, T,
                                          E, F, cv::CALIB_FIX_INTRINSIC);
        f.pair.R = toEigen3(R);
        f.pair.t = Eigen::Vector3d(T.at<double>(0), T.at<double>(1), T.at<double>(2));
    } catch (const cv::Exception& e) {
        *why = std::string("OpenCV's calibration failed: ") + e.what();
        return std::nullopt;
    }
    f.pair.camera = camera;
    f.pair.projector.width = pw;
    f.pair.projector.height = ph;
    f.pair.projector.K = toEigen3(Kp);
    f.pair.projector.K(0, 1) = 0;

    // Every view's board pose from the camera's corners (all of them).
    const cv::Mat Kc = toCv(camera.K);
    const auto& d = camera.distortion;
    const cv::Mat Dc = (cv::Mat_<double>(1, 5) << d.k1, d.k2, d.p1, d.p2, d.k3);
    f.boardR.resize(views.size());
    f.boardT.resize(views.size());
    for (size_t v = 0; v < views.size(); ++v) {
        std::vector<cv::Point2f> c;
        for (const auto& p : views[v].camera) c.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
        cv::Mat r, t;
        cv::solvePnP(object, c, Kc, Dc, r, t, false, cv::SOLVEPNP_ITERATIVE);
        cv::Mat Rm;
        cv::Rodrigues(r, Rm);
        f.boardR[v] = toEigen3(Rm);
        f.boardT[v] = Eigen::Vector3d(t.at<double>(0), t.at<double>(1), t.at<double>(2));
    }
    if (!o.jointRefine) return f;

    std::vector<Eigen::Vector3d> object3;
    for (const auto& p : object) object3.emplace_back(p.x, p.y, p.z);
    std::vector<Used> used;
    std::vector<GrayCodeView> kept;
    for (size_t i = 0; i < viewOf.size(); ++i) {
        const size_t v = viewOf[i];
        kept.push_back(views[v]);
        for (size_t k = 0; k < object.size(); ++k)
            used.push_back({i, k, views[v].projector[k] && !skip(static_cast<int>(k), v)});
    }
    const long n = 10 + 6 * static_cast<long>(kept.size());
    Eigen::VectorXd p(n);
    const Eigen::Matrix3d& K = f.pair.projector.K;
    p.head<4>() << K(0, 0), K(1, 1), K(0, 2), K(1, 2);
    p.segment<3>(4) = rotationVector(f.pair.R);
    p.segment<3>(7) = f.pair.t;
    for (size_t i = 0; i < kept.size(); ++i) {
        p.segment<3>(10 + 6 * static_cast<long>(i)) = rotationVector(f.boardR[viewOf[i]]);
        p.segment<3>(13 + 6 * static_cast<long>(i)) = f.boardT[viewOf[i]];
    }
    const Joint joint{camera, object3, kept, used};
    p = joint.refine(p, 40);
    const Eigen::VectorXd r = joint.residuals(p);
    f.fitRms = std::sqrt(r.squaredNorm() / (0.5 * static_cast<double>(r.size())));
    f.pair.projector.K << p[0], 0, p[2], 0, p[1], p[3], 0, 0, 1;
    f.pair.R = rotation(p.segment<3>(4));
    f.pair.t = p.segment<3>(7);
    for (size_t i = 0; i < kept.size(); ++i) {
        f.boardR[viewOf[i]] = rotation(p.segment<3>(10 + 6 * static_cast<long>(i)));
        f.boardT[viewOf[i]] = p.segment<3>(13 + 6 * static_cast<long>(i));
    }
    return f;
}

}  // namespace

std::optional<GrayCodeSolution> solveGrayCode(const CameraModel& camera, int projectorWidth, int projectorHeight,
                                              const BoardSpec& board, const std::vector<GrayCodeView>& views,
                                              const GrayCodeSolveOptions& o, std::string* why) {
    std::string ignored;
    if (!why) why = &ignored;
    const size_t corners = static_cast<size_t>(board.inner.area());
    for (const auto& v : views)
        if (v.camera.size() != corners || v.projector.size() != corners) {
            *why = "a view's corner count does not match the board";
            return std::nullopt;
        }
    const int every = o.holdOutEvery;
    const auto held = fit(camera, projectorWidth, projectorHeight, board, views, o,
                          [every](int k, size_t v) { return heldOutCorner(k, v, every); }, why);
    if (!held) return std::nullopt;

    GrayCodeSolution s;
    const Eigen::Matrix<double, 3, 4> Gh = held->pair.G();
    const std::vector<cv::Point3f> object = boardObjectPoints(board.inner, board.squareMetres);
    double sum = 0, sq = 0;
    for (size_t v = 0; v < views.size(); ++v)
        for (size_t k = 0; k < corners; ++k) {
            if (!views[v].projector[k] || !heldOutCorner(static_cast<int>(k), v, every)) continue;
            const Eigen::Vector3d X =
                held->boardR[v] * Eigen::Vector3d(object[k].x, object[k].y, object[k].z) + held->boardT[v];
            const Eigen::Vector3d q = Gh * X.homogeneous();
            const double e = (q.head<2>() / q.z() - *views[v].projector[k]).norm();
            sum += e;
            sq += e * e;
            s.heldOutMaxPx = std::max(s.heldOutMaxPx, e);
            ++s.heldOut;
        }
    if (s.heldOut > 0) {
        s.heldOutMeanPx = sum / s.heldOut;
        s.heldOutRmsPx = std::sqrt(sq / s.heldOut);
    }
    const std::optional<Fit> all =
        o.refitAll && every > 0
            ? fit(camera, projectorWidth, projectorHeight, board, views, o, [](int, size_t) { return false; }, why)
            : held;
    if (!all) return std::nullopt;
    s.pair = all->pair;
    s.G = s.pair.G();
    for (const auto& v : views) {
        int n = 0;
        for (const auto& p : v.projector) n += p ? 1 : 0;
        if (n >= o.minCorners) ++s.views;
    }
    s.points = all->points;
    s.projectorRmsPx = all->projectorRms;
    s.stereoRmsPx = all->stereoRms;
    s.fitRmsPx = all->fitRms;
    return s;
}

}  // namespace keystone::vision
