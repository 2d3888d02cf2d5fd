#include "vision/procam_captures.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>

#include "vision/calibration.hpp"
#include "vision/recording_reader.hpp"

namespace keystone::vision {

std::string serializeProCamRecording(const ProCamRecording& r) {
    cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    writeRecordedCamera(fs, r.camera);
    fs << "card_width" << r.cardSize.x() << "card_height" << r.cardSize.y();
    fs << "projector_width" << r.grid.width << "projector_height" << r.grid.height;
    fs << "grid_cols" << r.grid.cols << "grid_rows" << r.grid.rows << "grid_margin_px" << r.grid.marginPx
       << "grid_arm_px" << r.grid.armPx << "grid_thickness_px" << r.grid.thicknessPx;
    fs << "poses" << r.poses;
    return fs.releaseAndGetString();
}

ProCamRecording parseProCamRecording(const std::string& text, const std::string& source) {
    ProCamRecording r;
    r.camera = parseCameraCalibration(text, source);
    const RecordingReader keys(text, source);
    const auto number = [&](const char* key, double lo, double hi) { return keys.number(key, lo, hi); };
    const auto integer = [&](const char* key, int lo, int hi) { return keys.integer(key, lo, hi); };
    r.cardSize = {number("card_width", 0.05, 3), number("card_height", 0.05, 3)};
    r.grid.width = integer("projector_width", 16, 16384);
    r.grid.height = integer("projector_height", 16, 16384);
    r.grid.cols = integer("grid_cols", 1, 256);
    r.grid.rows = integer("grid_rows", 1, 256);
    r.grid.marginPx = number("grid_margin_px", 0, 4096);
    r.grid.armPx = integer("grid_arm_px", 1, 256);
    r.grid.thicknessPx = integer("grid_thickness_px", 1, 256);
    r.poses = integer("poses", 0, 1000);
    return r;
}

std::string procamFrameName(int pose, int frame) {
    char name[32];
    std::snprintf(name, sizeof name, "pose_%02d_%02d.png", pose, frame);
    return name;
}

std::optional<ProCamView> recordedView(const std::vector<cv::Mat>& frames, const CameraModel& camera,
                                       const CrossGrid& grid, double movedPx) {
    const size_t patterns = static_cast<size_t>(2 + grid.bits());
    if (frames.size() < patterns) return std::nullopt;
    const auto first = detectCardCorners(frames[0], camera);
    if (!first) return std::nullopt;
    ProCamView view;
    view.corners = *first;
    if (frames.size() > patterns) {
        if (const auto last = detectCardCorners(frames[patterns], camera)) {
            double moved = 0;
            for (size_t i = 0; i < 4; ++i) moved = std::max(moved, ((*last)[i] - (*first)[i]).norm());
            if (moved <= movedPx)
                for (size_t i = 0; i < 4; ++i) view.corners[i] = 0.5 * ((*first)[i] + (*last)[i]);
        }
    }
    const std::vector<cv::Mat> crossFrames(frames.begin(), frames.begin() + static_cast<long>(patterns));
    view.crosses = detectCrosses(crossFrames, view.corners, grid);
    return view;
}

}  // namespace keystone::vision
