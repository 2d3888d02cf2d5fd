// The renderer of the virtual rig.
//
// Every camera pixel is the average of supersample^2 sub-rays. The camera is
// fixed to the rig, so each sub-ray's direction is computed once (undistorting
// its pixel position through the lens model) and kept as normalised
// coordinates q = (x, y): the ray is X = z (x, y, 1), its parameter the depth
// z. Per frame, a sub-ray is intersected with the surface (in closed form for
// the plane: z = d / (n . q)), the wall's albedo is looked up at the hit, and
// the hit is projected into the projector, x_p ~ Kp (R X + t), to read the
// projector's light there. The projector image is prepared once per frame:
// decoded to linear light, padded with black, blurred by the defocus and
// multiplied by vignetting and gain, so each lookup is one bilinear sample.
// The averaged linear light is blurred by the camera optics and developed by
// the sensor model (sim/camera_effects.hpp: by default the camera's gamma and
// Gaussian noise).
//
// Time: with an exposure, each camera pixel's sub-rays sample the exposure
// at different moments (timeSamples of them, the sub-rays of several passes
// over the pixel), each moment with the wall's pose then and the share of
// the projector's colour fields lit in that slice of the exposure; with a
// rolling shutter every row has its own moments. The hand and the card are
// taken at the frame's time.
#include "sim/rig.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <mutex>
#include <numbers>
#include <optional>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <vector>

#include "sim/random.hpp"
#include "sim/wall.hpp"

namespace keystone::sim {

struct Rig::RenderCache {
    std::once_flag once;
    // Sub-ray (x, y) normalised undistorted coordinates: rows, then columns,
    // then the supersample^2 sub-rays of each pixel.
    std::vector<float> rays;
    std::unique_ptr<detail::WallAppearance> wall;
    int pad = 1;                    // black margin around the projector image, px
    cv::Mat vignette;               // CV_32F, padded projector size: gain x falloff
    std::array<float, 256> decode;  // projector 8-bit value -> linear light
};

namespace {

// Undistorts by Newton's method on the camera's own distort(), warm-started
// from the neighbouring sub-ray's solution: two or three steps instead of the
// cold start of CameraModel::undistort. The stopping test is on the residual
// in distorted pixels, so the table inverts distort() to 1e-9 px whatever the
// start; a forward-difference Jacobian only affects the rate of convergence.
Eigen::Vector2d undistortFrom(const vision::CameraModel& camera, const Eigen::Vector2d& px, Eigen::Vector2d guess) {
    constexpr double kStep = 1e-3;
    for (int it = 0; it < 30; ++it) {
        const Eigen::Vector2d f = camera.distort(guess);
        const Eigen::Vector2d r = f - px;
        if (r.squaredNorm() < 1e-18) return guess;
        Eigen::Matrix2d J;
        J.col(0) = (camera.distort(guess + Eigen::Vector2d(kStep, 0)) - f) / kStep;
        J.col(1) = (camera.distort(guess + Eigen::Vector2d(0, kStep)) - f) / kStep;
        guess -= J.inverse() * r;
    }
    return camera.undistort(px);  // not converged from this start: the careful way
}

std::vector<float> cameraRayTable(const vision::CameraModel& camera, int supersample) {
    const size_t perPixel = static_cast<size_t>(supersample) * static_cast<size_t>(supersample);
    std::vector<float> rays(static_cast<size_t>(camera.width) * static_cast<size_t>(camera.height) * perPixel * 2);
    const Eigen::Matrix3d Kinv = camera.K.inverse();
    size_t k = 0;
    for (int y = 0; y < camera.height; ++y) {
        // Warm start from the previous sub-ray along the row, shifted by the
        // step in pixels; the first of each row starts cold.
        Eigen::Vector2d prevPx(-1e9, 0), prevU(0, 0);
        for (int x = 0; x < camera.width; ++x) {
            for (int j = 0; j < supersample; ++j) {
                for (int i = 0; i < supersample; ++i) {
                    // Sub-pixel centres, symmetric about the pixel centre.
                    const Eigen::Vector2d px(x + (i + 0.5) / supersample - 0.5, y + (j + 0.5) / supersample - 0.5);
                    const Eigen::Vector2d u = prevPx.x() < -1e8 ? camera.undistort(px)
                                                                : undistortFrom(camera, px, prevU + (px - prevPx));
                    prevPx = px;
                    prevU = u;
                    const Eigen::Vector3d q = Kinv * u.homogeneous();
                    rays[k++] = static_cast<float>(q.x() / q.z());
                    rays[k++] = static_cast<float>(q.y() / q.z());
                }
            }
        }
    }
    return rays;
}

// Brightness over the (padded) projector image: gain x (1 - v r^2), r = 1 at
// the image corners, the usual smooth fall-off of a projection lens.
cv::Mat vignetteMap(const vision::ProjectorModel& projector, int pad, const RigOptics& optics) {
    cv::Mat map(projector.height + 2 * pad, projector.width + 2 * pad, CV_32F);
    const double cx = 0.5 * (projector.width - 1), cy = 0.5 * (projector.height - 1);
    const double r2corner = (cx + 0.5) * (cx + 0.5) + (cy + 0.5) * (cy + 0.5);
    for (int y = 0; y < map.rows; ++y) {
        auto* row = map.ptr<float>(y);
        const double dy = y - pad - cy;
        for (int x = 0; x < map.cols; ++x) {
            const double dx = x - pad - cx;
            const double r2 = (dx * dx + dy * dy) / r2corner;
            row[x] = static_cast<float>(optics.projectorGain * std::max(0.0, 1.0 - optics.vignetting * r2));
        }
    }
    return map;
}

}  // namespace

Rig::Rig(vision::ProCamPair pair, std::shared_ptr<const Surface> surface, WallLook look, RigOptics optics)
    : pair_(std::move(pair)), surface_(std::move(surface)), look_(look), optics_(optics),
      cache_(std::make_shared<RenderCache>()) {
    if (!surface_) throw std::invalid_argument("Rig needs a surface");
    if (pair_.camera.width <= 0 || pair_.camera.height <= 0 || pair_.projector.width <= 0 ||
        pair_.projector.height <= 0)
        throw std::invalid_argument("Rig needs positive camera and projector sizes");
    if (optics_.supersample < 1 || optics_.supersample > 8)
        throw std::invalid_argument("RigOptics::supersample must be 1..8");
    if (!(optics_.gamma > 0) || !(optics_.defocusSigmaPx >= 0) || !(optics_.blurSigmaPx >= 0) ||
        !(optics_.noiseSigma >= 0))
        throw std::invalid_argument("RigOptics: gamma must be positive, blur and noise non-negative");
}

const Rig::RenderCache& Rig::renderCache() const {
    std::call_once(cache_->once, [this] {
        RenderCache& c = *cache_;
        c.rays = cameraRayTable(pair_.camera, optics_.supersample);
        c.wall = std::make_unique<detail::WallAppearance>(look_);
        // OpenCV sizes a float Gaussian kernel to +-4 sigma; one more pixel of
        // black keeps the bilinear lookups of the outermost ring inside.
        c.pad = static_cast<int>(std::ceil(4 * optics_.defocusSigmaPx)) + 1;
        c.vignette = vignetteMap(pair_.projector, c.pad, optics_);
        for (int v = 0; v < 256; ++v) c.decode[static_cast<size_t>(v)] = static_cast<float>(std::pow(v / 255.0, optics_.gamma));
    });
    return *cache_;
}

cv::Mat Rig::render(const cv::Mat& projectorImage, const Pose& wall, uint64_t seed) const {
    Shot shot;
    shot.pose = wall;
    return render(projectorImage, shot, seed);
}

cv::Mat Rig::render(const cv::Mat& projectorImage, const Shot& shot, uint64_t seed) const {
    cv::Mat linear = renderLinear(projectorImage, shot);
    if (optics_.blurSigmaPx > 0)
        cv::GaussianBlur(linear, linear, cv::Size(), optics_.blurSigmaPx, optics_.blurSigmaPx, cv::BORDER_REPLICATE);
    // Camera transfer and sensor noise (seeded streams in a fixed order: the
    // frame is a pure function of its inputs and seed).
    DevelopInput in;
    in.gamma = optics_.gamma;
    in.noiseSigma = optics_.noiseSigma;
    in.time = shot.time;
    in.frameSeed = seed;
    in.sensorSeed = look_.seed;
    return developFrame(linear, optics_.sensor, in);
}

namespace {

// The wall (and the card on it) at one moment, in the forms the ray loop
// needs, and the projector's field weights over that moment's slice of the
// exposure.
struct Moment {
    Eigen::Matrix3d RwT;
    Eigen::Vector3d t, n, originWall;
    double d = 0;
    Eigen::Matrix3d RckT;
    Eigen::Vector3d tck, nk;
    double dk = 0;
    cv::Matx33f mix;  // projector field light -> BGR light, primaries x field weights
};

}  // namespace

cv::Mat Rig::renderLinear(const cv::Mat& projectorImage, const Shot& shot) const {
    const vision::CameraModel& cam = pair_.camera;
    const vision::ProjectorModel& proj = pair_.projector;
    if (projectorImage.type() != CV_8UC3 || projectorImage.cols != proj.width || projectorImage.rows != proj.height)
        throw std::invalid_argument("Rig::render needs an 8-bit BGR image of the projector's size");
    const RenderCache& cache = renderCache();
    const detail::WallAppearance& look = *cache.wall;
    const int pad = cache.pad;

    // Projector light per field, linear, padded, defocused, with vignetting
    // and gain; the black level lights the whole image.
    const float black = optics_.projectorLight.contrast > 0 ? static_cast<float>(1.0 / optics_.projectorLight.contrast) : 0.0f;
    cv::Mat light(proj.height + 2 * pad, proj.width + 2 * pad, CV_32FC3, cv::Scalar::all(0));
    for (int y = 0; y < proj.height; ++y) {
        const uchar* src = projectorImage.ptr<uchar>(y);
        float* dst = light.ptr<float>(y + pad) + 3 * pad;
        if (black > 0)
            for (int i = 0; i < 3 * proj.width; ++i) dst[i] = black + (1 - black) * cache.decode[src[i]];
        else
            for (int i = 0; i < 3 * proj.width; ++i) dst[i] = cache.decode[src[i]];
    }
    if (optics_.defocusSigmaPx > 0)
        cv::GaussianBlur(light, light, cv::Size(), optics_.defocusSigmaPx, optics_.defocusSigmaPx, cv::BORDER_CONSTANT);
    for (int y = 0; y < light.rows; ++y) {
        float* row = light.ptr<float>(y);
        const float* v = cache.vignette.ptr<float>(y);
        for (int x = 0; x < light.cols; ++x) {
            row[3 * x] *= v[x];
            row[3 * x + 1] *= v[x];
            row[3 * x + 2] *= v[x];
        }
    }
    const int lightCols = light.cols, lightRows = light.rows;
    const auto lightStep = static_cast<ptrdiff_t>(light.step1());
    const float* lightData = light.ptr<float>(0);

    // Camera-frame point -> homogeneous padded projector pixel: A X + b.
    Eigen::Matrix3d Kpad = proj.K;
    Kpad(0, 2) += pad;
    Kpad(1, 2) += pad;
    const Eigen::Matrix3d A = Kpad * pair_.R;
    const Eigen::Vector3d b = Kpad * pair_.t;

    // Bilinear projector light per field at camera-frame point X; black outside.
    const auto projectorLight = [&](const Eigen::Vector3d& X, float* out) {
        out[0] = out[1] = out[2] = 0;
        const Eigen::Vector3d h = A * X + b;
        if (!(h.z() > 0)) return;  // behind the projector
        const double u = h.x() / h.z(), v = h.y() / h.z();
        if (!(u >= 0 && v >= 0 && u < lightCols - 1 && v < lightRows - 1)) return;
        const int i0 = static_cast<int>(u), j0 = static_cast<int>(v);
        const auto fu = static_cast<float>(u - i0), fv = static_cast<float>(v - j0);
        const float* p0 = lightData + j0 * lightStep + 3 * i0;
        const float* p1 = p0 + lightStep;
        for (int c = 0; c < 3; ++c)
            out[c] = (1 - fv) * ((1 - fu) * p0[c] + fu * p0[3 + c]) + fv * ((1 - fu) * p1[c] + fu * p1[3 + c]);
    };

    // The moments: per row (rolling shutter) and per slice of the exposure
    // (motion blur, the DLP fields), `slots` of them per row.
    const int ss2 = optics_.supersample * optics_.supersample;
    const double exposure = optics_.exposureMs * 1e-3, readout = optics_.readoutMs * 1e-3;
    const bool timed = exposure > 0;
    const int passes = timed ? std::max(1, (optics_.timeSamples + ss2 - 1) / ss2) : 1;
    const int slots = timed ? passes * ss2 : 1;
    const bool perRow = readout > 0 || (optics_.dlp.enabled && !timed) || timed;
    const bool moving = static_cast<bool>(shot.poseAt) && (readout > 0 || timed);
    const bool identityMix = !optics_.dlp.enabled && optics_.projectorLight.primaries == cv::Matx33f::eye();
    const int momentRows = perRow ? cam.height : 1;
    std::vector<Moment> moments(static_cast<size_t>(momentRows) * static_cast<size_t>(slots));
    const Eigen::Vector3d Cp = pair_.projectorCentre();
    for (int r = 0; r < momentRows; ++r) {
        const double rowTime = shot.time + (cam.height > 1 && perRow ? (r - 0.5 * (cam.height - 1)) * readout / (cam.height - 1) : 0.0);
        for (int j = 0; j < slots; ++j) {
            const double t0 = rowTime + exposure * (static_cast<double>(j) / slots - 0.5);
            const double t1 = rowTime + exposure * (static_cast<double>(j + 1) / slots - 0.5);
            const Pose wall = moving ? shot.poseAt(0.5 * (t0 + t1)) : shot.pose;
            Moment& m = moments[static_cast<size_t>(r) * static_cast<size_t>(slots) + static_cast<size_t>(j)];
            m.RwT = wall.R.transpose();
            m.t = wall.t;
            m.n = wall.R.col(2);
            m.d = m.n.dot(wall.t);
            m.originWall = -m.RwT * wall.t;
            const Pose cardPose = look_.cardMotion ? look_.cardMotion(0.5 * (t0 + t1)) : look_.cardPose;
            const Eigen::Matrix3d Rck = wall.R * cardPose.R;
            m.RckT = Rck.transpose();
            m.tck = wall.R * cardPose.t + wall.t;
            m.nk = Rck.col(2);
            m.dk = m.nk.dot(m.tck);
            // The fields a row sees over its whole exposure: every moment of
            // the row gets them (the sub-rays sample the moments at slightly
            // different places, and per-moment fields would colour edges
            // that the row as a whole sees evenly).
            const cv::Vec3f w = dlpFieldWeights(optics_.dlp, rowTime - 0.5 * exposure, rowTime + 0.5 * exposure);
            m.mix = optics_.projectorLight.primaries * cv::Matx33f::diag(w);
        }
    }

    const bool planar = surface_->isPlanar();
    const bool card = look_.cardSize.x() > 0 && look_.cardSize.y() > 0;
    const double halfW = 0.5 * look_.cardSize.x(), halfH = 0.5 * look_.cardSize.y();
    const auto onCard = [&](const Moment& m, const Eigen::Vector3d& X) {
        const Eigen::Vector3d Xk = m.RckT * (X - m.tck);
        return std::abs(Xk.x()) <= halfW && std::abs(Xk.y()) <= halfH;
    };
    // The card's albedo at camera-frame point X on it: plain, or the
    // printed checkerboard's ink and paper. The print is prefiltered: each
    // square's edge ramps linearly over one camera pixel's footprint
    // (depth / fx), as the sum of sub-rays would see it with many more of
    // them. The ramps are products of the distances to the two nearest edges,
    // so the 50% level is exactly on the edges and the corners stay where
    // they are; a hard edge seen by 2 x 2 sub-rays moves them, and a
    // calibration from them, by a few tenths of a percent.
    const bool printed = look_.cardChecker.width > 0 && look_.cardChecker.height > 0 && look_.cardSquare > 0;
    const double checkerLeft = -0.5 * look_.cardChecker.width * look_.cardSquare;
    const double checkerTop = -0.5 * look_.cardChecker.height * look_.cardSquare;
    const double pixelAngle = 1.0 / cam.K(0, 0);
    const auto cardAlbedoAt = [&](const Moment& m, const Eigen::Vector3d& X) {
        const auto paper = static_cast<float>(look_.cardAlbedo);
        if (!printed) return paper;
        const Eigen::Vector3d Xk = m.RckT * (X - m.tck);
        const double u = (Xk.x() - checkerLeft) / look_.cardSquare, v = (Xk.y() - checkerTop) / look_.cardSquare;
        if (u < 0 || v < 0 || u >= look_.cardChecker.width || v >= look_.cardChecker.height) return paper;
        const double ramp = std::max(1e-9, 0.5 * X.z() * pixelAngle / look_.cardSquare);  // half a pixel, in squares
        const auto side = [&](double w) {
            const double i = std::floor(w), f = w - i;
            const double s = std::min(1.0, std::min(f, 1 - f) / ramp);
            return static_cast<long>(i) % 2 == 0 ? s : -s;
        };
        // +1 deep in an inked square (even column + row), -1 deep in paper.
        const double ink = 0.5 + 0.5 * side(u) * side(v);
        return static_cast<float>(ink * look_.cardInkAlbedo + (1 - ink) * look_.cardAlbedo);
    };
    // Whether the card stands between the projector and wall point X.
    const auto inCardShadow = [&](const Moment& m, const Eigen::Vector3d& X) {
        const Eigen::Vector3d seg = X - Cp;
        const double den = m.nk.dot(seg);
        if (std::abs(den) < 1e-15) return false;
        const double lambda = (m.dk - m.nk.dot(Cp)) / den;
        return lambda > 0 && lambda < 1 && onCard(m, Cp + lambda * seg);
    };
    // Where the segment from the projector to wall-frame point Xw crosses the
    // wall-parallel plane z_w = zPlane (nullopt when it does not).
    const auto crossing = [&](const Moment& m, const Eigen::Vector3d& Xw, double zPlane) -> std::optional<Eigen::Vector2d> {
        const Eigen::Vector3d Cw = m.RwT * (Cp - m.t);
        const double den = Xw.z() - Cw.z();
        if (std::abs(den) < 1e-15) return std::nullopt;
        const double lambda = (zPlane - Cw.z()) / den;
        if (!(lambda > 0 && lambda < 1)) return std::nullopt;
        const Eigen::Vector3d P = Cw + lambda * (Xw - Cw);
        return Eigen::Vector2d(P.x(), P.y());
    };
    const Occluder& hand = look_.hand;
    const WallEdge& edge = look_.edge;
    const bool edgeOn = edge.enabled && planar;
    const double handTime = shot.time;
    const auto inHandShadow = [&](const Moment& m, const Eigen::Vector3d& Xw) {
        const auto p = crossing(m, Xw, -hand.depth);
        return p && hand.covers(p->x(), p->y(), handTime);
    };

    const float ambient = static_cast<float>(optics_.ambient);
    const float weight = 1.0f / static_cast<float>(ss2 * passes);
    cv::Mat linear(cam.height, cam.width, CV_32FC3);
    for (int y = 0; y < cam.height; ++y) {
        float* out = linear.ptr<float>(y);
        const Moment* rowMoments = &moments[static_cast<size_t>(perRow ? y : 0) * static_cast<size_t>(slots)];
        const float* rowRays = cache.rays.data() + static_cast<size_t>(y) * static_cast<size_t>(cam.width) * static_cast<size_t>(ss2) * 2;
        for (int x = 0; x < cam.width; ++x, out += 3) {
            float acc[3] = {0, 0, 0};
            const float* pixelRays = rowRays + static_cast<size_t>(x) * static_cast<size_t>(ss2) * 2;
            for (int p = 0; p < passes; ++p) {
                const float* ray = pixelRays;
                for (int k = 0; k < ss2; ++k, ray += 2) {
                    const Moment& m = rowMoments[slots > 1 ? p * ss2 + k : 0];
                    const Eigen::Vector3d q(ray[0], ray[1], 1.0);
                    // Wall hit: depth z and wall-frame (x, y).
                    double z = 0, wx = 0, wy = 0;
                    bool hit = false;
                    if (planar) {
                        const double nq = m.n.dot(q);
                        if (nq != 0) {
                            z = m.d / nq;
                            hit = z > 0;
                            if (hit) {
                                const Eigen::Vector3d Xw = m.RwT * (z * q - m.t);
                                wx = Xw.x();
                                wy = Xw.y();
                            }
                        }
                    } else if (const auto Xw = surface_->intersect(m.originWall, m.RwT * q.normalized())) {
                        const Eigen::Vector3d Xc = m.RwT.transpose() * *Xw + m.t;
                        z = Xc.z();
                        hit = z > 0;
                        wx = Xw->x();
                        wy = Xw->y();
                    }
                    cv::Vec3f albedo;
                    float lit[3] = {0, 0, 0};
                    bool front = false;  // the card or the hand, in front of the wall
                    if (card) {
                        const double nq = m.nk.dot(q);
                        const double zc = nq != 0 ? m.dk / nq : -1;
                        if (zc > 0 && (!hit || zc < z) && onCard(m, zc * q)) {
                            front = true;
                            albedo = cv::Vec3f::all(cardAlbedoAt(m, zc * q));
                            projectorLight(zc * q, lit);
                        }
                    }
                    if (!front && hand.enabled) {
                        const double nq = m.n.dot(q);
                        const double zh = nq != 0 ? (m.d - hand.depth) / nq : -1;
                        if (zh > 0 && (!hit || zh < z)) {
                            const Eigen::Vector3d Xh = m.RwT * (zh * q - m.t);
                            if (hand.covers(Xh.x(), Xh.y(), handTime)) {
                                front = true;
                                albedo = hand.albedo;
                                projectorLight(zh * q, lit);
                            }
                        }
                    }
                    if (!front) {
                        if (!hit) continue;  // nothing there: no light
                        Eigen::Vector3d X = z * q;
                        bool shadow = false;
                        if (edgeOn && wx > edge.x) {
                            // Past the wall's edge: the surface behind, or the
                            // step between the two, which the projector does not reach.
                            const double nq = m.n.dot(q);
                            const double z2 = (m.d + edge.depth) / nq;
                            const Eigen::Vector3d Xw2 = m.RwT * (z2 * q - m.t);
                            if (Xw2.x() > edge.x) {
                                X = z2 * q;
                                albedo = edge.albedo;
                                const auto cut = crossing(m, Xw2, 0.0);
                                shadow = cut && cut->x() < edge.x;
                            } else {
                                albedo = edge.albedo * 0.5f;
                                shadow = true;
                            }
                        } else {
                            albedo = look.albedo(wx, wy);
                        }
                        if (!shadow && card) shadow = inCardShadow(m, X);
                        if (!shadow && hand.enabled) shadow = inHandShadow(m, m.RwT * (X - m.t));
                        if (!shadow) projectorLight(X, lit);
                    }
                    if (identityMix) {
                        for (int c = 0; c < 3; ++c) acc[c] += albedo[c] * (ambient + lit[c]);
                    } else {
                        for (int c = 0; c < 3; ++c)
                            acc[c] += albedo[c] * (ambient + m.mix(c, 0) * lit[0] + m.mix(c, 1) * lit[1] + m.mix(c, 2) * lit[2]);
                    }
                }
            }
            for (int c = 0; c < 3; ++c) out[c] = acc[c] * weight;
        }
    }
    return linear;
}

vision::Plane Rig::truthPlane(const Pose& wall) const {
    // The wall's z axis points into the wall, away from a camera in front of
    // it, so n = R e_z and d = n . t come out with d > 0.
    vision::Plane plane;
    plane.n = wall.R.col(2);
    plane.d = plane.n.dot(wall.t);
    return plane;
}

std::optional<Eigen::Vector2d> Rig::projectorToCamera(const Eigen::Vector2d& xp, const Pose& wall) const {
    const Eigen::Vector3d dirCam = pair_.R.transpose() * (pair_.projector.K.inverse() * xp.homogeneous());
    const Eigen::Vector3d origin = wall.toWall(pair_.projectorCentre());
    const Eigen::Vector3d dir = (wall.R.transpose() * dirCam).normalized();
    const auto Xw = surface_->intersect(origin, dir);
    if (!Xw) return std::nullopt;
    const Eigen::Vector3d Xc = wall.toCamera(*Xw);
    if (!(Xc.z() > 0)) return std::nullopt;
    return pair_.camera.project(Xc);
}

vision::ProCamPair defaultPair(int cameraWidth, int cameraHeight) {
    if (cameraWidth <= 0 || cameraHeight <= 0) throw std::invalid_argument("defaultPair needs a positive camera size");
    vision::ProCamPair pair;
    // Camera: the 640x480 numbers, scaled for other sizes with the pixel-centre
    // convention (a pixel edge at -0.5 stays at -0.5: c' = s (c + 0.5) - 0.5).
    const double sx = cameraWidth / 640.0, sy = cameraHeight / 480.0;
    pair.camera.width = cameraWidth;
    pair.camera.height = cameraHeight;
    pair.camera.K << 600.0 * sx, 0, sx * (322.0 + 0.5) - 0.5,  //
        0, 600.0 * sy, sy * (238.0 + 0.5) - 0.5,                //
        0, 0, 1;
    pair.camera.distortion = {-0.05, 0.01, 4e-4, -3e-4, 0.0};

    // Projector: 854x480, throw ratio ~1.2, offset lens (principal point near
    // the bottom edge, so the picture is cast upwards).
    pair.projector.width = 854;
    pair.projector.height = 480;
    pair.projector.K << 1000.0, 0, 426.5,  //
        0, 1000.0, 432.0,                  //
        0, 0, 1;

    // The camera module is tilted up to look at the middle of the offset
    // projection: the projector image's centre row (239.5) is atan(192.5 /
    // 1000) above the projector axis. The projector sits 6 cm to the right
    // and is toed in by 2 degrees, so the two views cross at ~1.7 m.
    const double pitch = std::atan((432.0 - 239.5) / 1000.0);
    const double toeIn = 2.0 * std::numbers::pi / 180.0;
    pair.R = (Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(toeIn, Eigen::Vector3d::UnitY()))
                 .toRotationMatrix();
    pair.t = Eigen::Vector3d(-0.060, 0.004, -0.002);
    return pair;
}

}  // namespace keystone::sim
