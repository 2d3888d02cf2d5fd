#include "sim/envelope.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "sim/evaluation.hpp"
#include "sim/scenario.hpp"
#include "vision/planar/tracker.hpp"

namespace keystone::sim {

namespace {

double percentile(std::vector<double> v, double p) {
    if (v.empty()) return NAN;
    std::sort(v.begin(), v.end());
    return v[static_cast<size_t>(std::min<double>(static_cast<double>(v.size() - 1), p * static_cast<double>(v.size())))];
}

}  // namespace

bool EnvelopeResult::meetsGates() const {
    return judged > 0 && lockRate >= 0.98 && cornerMeanPx <= 0.3 && angleMedianDeg <= 0.5 && angleP95Deg <= 1.5 &&
           aspectMedian <= 0.005 && areaMin >= 0.9 && alwaysInside && wrongLocks == 0;
}

std::vector<EnvelopeCell> envelopeCells(bool quick) {
    std::vector<EnvelopeCell> c;
    const auto add = [&](const std::string& group, const std::string& label, const std::string& effects,
                         bool promised = true, const std::string& scenario = "hold") {
        c.push_back({group, label, scenario, effects, promised});
    };
    add("nominal", "nominal (640x480, 56 deg, 2 m, frame 7 px)", "");
    if (quick) {
        add("frame", "frame 3 camera px", "frame_px=3");
        add("camera", "320x240", "size=320x240");
        add("lens", "k1 = -0.3", "k1=-0.3,k2=0.08");
        add("pose", "yaw 45", "yaw=45");
        add("projector", "offset 0%", "offset=0");
        add("room", "ambient 2x green", "ambient=2");
        add("camera fx", "webcam (MJPEG q70, AE/AWB drift, Bayer)", "webcam");
        add("time", "picam on a fast pan (rolling shutter, blur)", "picam", true, "pan");
        add("projector fx", "DLP 120 Hz, 4 ms, rolling", "dlp_short");
        add("room fx", "hand crossing", "hand");
        add("combined", "frame 2 px at 320x240, webcam", "frame_px=2,size=320x240,webcam");
        add("outside", "frame 1 px", "frame_px=1", false);
        return c;
    }
    for (const char* px : {"2", "3", "4"}) add("frame", std::string("frame ") + px + " camera px", std::string("frame_px=") + px);
    add("camera", "320x240", "size=320x240");
    add("camera", "1280x720", "size=1280x720");
    for (const char* f : {"50", "70", "90"}) add("lens", std::string("fov ") + f + " deg", std::string("fov=") + f);
    add("lens", "k1 = -0.3, k2 = 0.08", "k1=-0.3,k2=0.08");
    add("lens", "k1 = -0.15", "k1=-0.15,k2=0");
    add("lens", "k1 = +0.15", "k1=0.15,k2=0");
    add("lens", "k1 = +0.3", "k1=0.3,k2=0");
    for (const char* d : {"0.5", "1", "3", "4"}) add("pose", std::string("distance ") + d + " m", std::string("distance=") + d);
    for (const char* y : {"0", "30", "45"}) add("pose", std::string("yaw ") + y + " deg", std::string("yaw=") + y);
    for (const char* p : {"15", "30"}) add("pose", std::string("pitch ") + p + " deg", std::string("pitch=") + p);
    for (const char* o : {"0", "50", "100"}) add("projector", std::string("offset ") + o + "%", std::string("offset=") + o);
    add("projector", "baseline 3 cm", "baseline=0.03");
    add("projector", "baseline 15 cm", "baseline=0.15");
    for (const char* a : {"0.5", "1", "2"}) add("room", std::string("ambient ") + a + "x green", std::string("ambient=") + a);
    add("camera fx", "webcam (MJPEG q70, AE/AWB drift, Bayer)", "webcam");
    add("camera fx", "YUYV 4:2:2", "chroma=yuyv");
    add("camera fx", "NV12 4:2:0, filmic tone", "chroma=nv12,tone=filmic");
    add("camera fx", "photon + read noise, black level, hot px", "photon=6000,black=0.02,hot,noise=0");
    add("camera fx", "AE and AWB chasing", "ae=chase,awb=chase");
    add("camera fx", "lens vignetting 0.4", "vignetting=0.4");
    add("time", "picam (rolling 28 ms, 12 ms exposure)", "picam");
    add("time", "picam on a fast pan", "picam", true, "pan");
    add("time", "15 ms blur on a fast pan", "exposure=15", true, "pan");
    add("time", "dropped 10%, jitter 4 ms", "drop=0.1,jitter=4");
    add("projector fx", "DLP 120 Hz, 4 ms, rolling", "dlp_short");
    add("projector fx", "DLP 240 Hz, 4 ms, rolling", "dlp_short,dlp=240");
    add("room fx", "brick wall", "wall=brick");
    add("room fx", "wallpaper", "wall=wallpaper");
    add("room fx", "green poster", "poster");
    add("room fx", "green content to the edge", "green_content");
    add("room fx", "hand crossing", "hand");
    add("room fx", "over the wall's edge", "wall_edge=0.8");
    add("room fx", "a side off the view (camera turned 14 deg)", "turn=-14");
    add("combined", "frame 2 px at 320x240, webcam", "frame_px=2,size=320x240,webcam");
    add("combined", "wide lens k1 -0.3, offset 100%, yaw 45, 4 m", "fov=90,k1=-0.3,k2=0.08,offset=100,yaw=45,distance=4");
    add("combined", "picam, frame 3 px, ambient 2x, poster, green content, brick",
        "picam,frame_px=3,ambient=2,poster,green_content,wall=brick");
    add("combined", "pan: picam, DLP, hand, frame 4 px", "picam,dlp=120,frame_px=4,hand", true, "pan");
    add("outside", "frame 1 px", "frame_px=1", false);
    add("outside", "ambient 4x green", "ambient=4", false);
    add("outside", "yaw 60 deg", "yaw=60", false);
    add("outside", "distance 6 m", "distance=6", false);
    add("outside", "k1 = -0.45", "k1=-0.45,k2=0.1", false);
    add("outside", "fov 110 deg", "fov=110", false);
    return c;
}

EnvelopeResult runEnvelopeCell(const EnvelopeCell& cell, int frames, unsigned long long seed) {
    ScenarioOptions options;
    options.frames = frames;
    options.seed = seed;
    options.effects = cell.effects;
    const Scenario scene = makeScenario(cell.scenario, options);
    const vision::ProCamPair& pair = scene.rig.pair();
    const vision::TrackerConfig cfg = trackerConfigFor(scene);
    vision::PlanarTracker tracker(pair, cfg);

    EnvelopeResult r;
    r.cell = cell;
    r.frames = scene.frameCount();
    r.greenFramePx = scene.greenFramePx;
    r.frameCameraPx = scene.greenFramePx * pair.camera.K(0, 0) / pair.projector.K(0, 0);
    const int skip = std::max(5, frames / 6);
    std::vector<double> corner, angle, aspect, ms;
    r.areaMin = 1e9;
    for (int i = 0; i < scene.frameCount(); ++i) {
        const cv::Mat frame = scene.renderFrame(i);
        const auto start = std::chrono::steady_clock::now();
        const vision::TrackResult result = tracker.process(frame, scene.timestamp(i));
        ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
        EnvelopeFrame& f = r.trace.emplace_back();
        f.frame = i;
        f.ms = ms.back();
        f.sidesSeen = result.sidesSeen;
        f.residualPx = result.residualPx;
        f.filterScore = result.filterScore;
        const bool tracking = result.state == vision::TrackState::Tracking && result.plane && result.correction;
        const vision::Plane truth = scene.truthPlane(i);
        const RectangleQuality q =
            tracking ? rectangleQuality(pair, truth, result.correction->prewarp, cfg.contentWidth, cfg.contentHeight,
                                        cfg.greenFramePx)
                     : RectangleQuality{};
        if (tracking) {
            f.tracking = true;
            f.cornerErrorPx = cornerErrorPx(pair, *result.plane, truth);
            f.angleErrorDeg = q.valid ? q.maxAngleErrorDeg : 90.0;
        }
        if (i < skip) continue;
        ++r.judged;
        if (!tracking) continue;
        ++r.tracked;
        const double e = f.cornerErrorPx;
        corner.push_back(e);
        if (e > 2.0) ++r.wrongLocks;
        angle.push_back(q.valid ? q.maxAngleErrorDeg : 90.0);
        aspect.push_back(q.valid ? q.aspectError : 1.0);
        r.areaMin = std::min(r.areaMin, q.valid ? q.areaRatio : 0.0);
        r.alwaysInside = r.alwaysInside && q.insideProjector;
    }
    r.lockRate = r.judged ? static_cast<double>(r.tracked) / r.judged : 0.0;
    r.cornerMeanPx = corner.empty() ? NAN : std::accumulate(corner.begin(), corner.end(), 0.0) / static_cast<double>(corner.size());
    r.angleMedianDeg = percentile(angle, 0.5);
    r.angleP95Deg = percentile(angle, 0.95);
    r.aspectMedian = percentile(aspect, 0.5);
    if (corner.empty()) r.areaMin = NAN;
    r.msMedian = percentile(ms, 0.5);
    return r;
}

}  // namespace keystone::sim
