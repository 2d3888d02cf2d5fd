#include "vision/surface/warp_map.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace keystone::vision::surface {

WarpMap makeWarpMap(const SurfaceMapping& mapping, const cv::Rect2d& targetRect, cv::Size content,
                    cv::Size projector, double extendPx) {
    if (content.width <= 0 || content.height <= 0 || projector.width <= 0 || projector.height <= 0)
        throw std::invalid_argument("warp map needs positive content and projector sizes");
    WarpMap w;
    w.targetRect = targetRect;
    w.content = content;
    w.mapX.create(projector, CV_32F);
    w.mapY.create(projector, CV_32F);
    Eigen::Vector2d lo = mapping.projectorCorners[0], hi = lo;
    for (const auto& p : mapping.projectorCorners) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
    lo -= Eigen::Vector2d(extendPx, extendPx);
    hi += Eigen::Vector2d(extendPx, extendPx);
    const Similarity S = Similarity::fill(targetRect, content);
    const double x1 = targetRect.x + targetRect.width, y1 = targetRect.y + targetRect.height;
    for (int y = 0; y < projector.height; ++y) {
        float* mx = w.mapX.ptr<float>(y);
        float* my = w.mapY.ptr<float>(y);
        for (int x = 0; x < projector.width; ++x) {
            mx[x] = my[x] = -1.0f;
            if (x < lo.x() || x > hi.x() || y < lo.y() || y > hi.y()) continue;
            const Eigen::Vector2d c = mapping.camFromProj(Eigen::Vector2d(x, y));
            if (!(c.x() >= targetRect.x && c.x() <= x1 && c.y() >= targetRect.y && c.y() <= y1)) continue;
            const Eigen::Vector2d q = S.toContent(c);
            mx[x] = static_cast<float>(std::clamp(q.x(), 0.0, content.width - 1.0));
            my[x] = static_cast<float>(std::clamp(q.y(), 0.0, content.height - 1.0));
        }
    }
    return w;
}

std::string serializeWarpMap(const WarpMap& map, double rmsCameraPx, double rmsProjectorPx,
                             const std::function<void(cv::FileStorage&)>& extra) {
    cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
    fs << "map_x" << map.mapX << "map_y" << map.mapY;
    fs << "target_rect" << cv::Mat(cv::Matx14d(map.targetRect.x, map.targetRect.y, map.targetRect.width,
                                               map.targetRect.height));
    fs << "content_width" << map.content.width << "content_height" << map.content.height;
    fs << "fit_rms_camera_px" << rmsCameraPx << "fit_rms_projector_px" << rmsProjectorPx;
    if (!map.blend.empty()) fs << "blend_mask" << map.blend;
    if (extra) extra(fs);
    return fs.releaseAndGetString();
}

WarpMap parseWarpMap(const std::string& yaml, const std::string& origin) {
    const auto fail = [&](const std::string& key, const std::string& why) {
        return std::runtime_error(origin + ": " + key + ": " + why);
    };
    cv::FileStorage fs;
    try {
        fs.open(yaml, cv::FileStorage::READ | cv::FileStorage::MEMORY);
    } catch (const cv::Exception& e) {
        throw std::runtime_error(origin + ": not a FileStorage file: " + e.msg);
    }
    if (!fs.isOpened()) throw std::runtime_error(origin + ": not a FileStorage file");
    WarpMap w;
    for (const char* key : {"map_x", "map_y"}) {
        cv::Mat m;
        try {
            fs[key] >> m;
        } catch (const cv::Exception&) {
            throw fail(key, "not a matrix");
        }
        if (m.empty()) throw fail(key, "missing");
        if (m.type() != CV_32FC1) throw fail(key, "not a CV_32F matrix");
        if (!cv::checkRange(m)) throw fail(key, "non-finite value");
        (std::string(key) == "map_x" ? w.mapX : w.mapY) = m;
    }
    if (w.mapX.size() != w.mapY.size()) throw fail("map_y", "size differs from map_x");
    cv::Mat r;
    try {
        fs["target_rect"] >> r;
    } catch (const cv::Exception&) {
        throw fail("target_rect", "not a matrix");
    }
    if (r.total() != 4) throw fail("target_rect", "not 1x4");
    r.convertTo(r, CV_64F);
    if (!cv::checkRange(r) || !(r.at<double>(2) > 0) || !(r.at<double>(3) > 0))
        throw fail("target_rect", "needs finite x, y and positive w, h");
    w.targetRect = cv::Rect2d(r.at<double>(0), r.at<double>(1), r.at<double>(2), r.at<double>(3));
    const cv::FileNode cw = fs["content_width"], ch = fs["content_height"];
    if (cw.isInt() && ch.isInt()) w.content = cv::Size(static_cast<int>(cw), static_cast<int>(ch));
    if (!fs["blend_mask"].empty()) {
        try {
            fs["blend_mask"] >> w.blend;
        } catch (const cv::Exception&) {
            throw fail("blend_mask", "not a matrix");
        }
        if (w.blend.type() != CV_32FC1) throw fail("blend_mask", "not a CV_32F matrix");
        if (w.blend.size() != w.mapX.size()) throw fail("blend_mask", "size differs from map_x");
        if (!cv::checkRange(w.blend, true, nullptr, 0.0, 1.0 + 1e-6)) throw fail("blend_mask", "values outside [0, 1]");
    }
    return w;
}

}  // namespace keystone::vision::surface
