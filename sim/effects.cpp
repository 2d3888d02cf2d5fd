#include "sim/effects.hpp"

#include <Eigen/Geometry>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <map>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "sim/scenario.hpp"

namespace keystone::sim {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct Known {
    const char* name;
    const char* help;
};

// Geometry first, then the rest; the order of this table is that of --help.
const Known kKnown[] = {
    {"size", "size=WxH: camera size (320x240 .. 1280x720 in the envelope)"},
    {"fov", "fov=DEG: camera horizontal field of view (board default 56)"},
    {"k1", "k1=K: radial distortion k1 (board default -0.05)"},
    {"k2", "k2=K: radial distortion k2 (board default 0.01)"},
    {"offset", "offset=PCT: projector vertical lens offset, 0 centred .. 100 (board default 80)"},
    {"baseline", "baseline=M: camera-projector baseline, metres (board default 0.06)"},
    {"turn", "turn=DEG: camera turned right of the projector's axis (a side of the frame off the view)"},
    {"distance", "distance=M: mean distance to the wall"},
    {"yaw", "yaw=DEG: mean yaw to the wall"},
    {"pitch", "pitch=DEG: mean pitch to the wall"},
    {"frame_px", "frame_px=N: green frame width in camera pixels (converted to projector pixels)"},
    {"green_px", "green_px=N: green frame width in projector pixels (default 12)"},
    {"knock_yaw", "knock_yaw=DEG: the camera turned right on its mount since calibration (the true pair, not the file's)"},
    {"knock_pitch", "knock_pitch=DEG: the camera tilted up on its mount since calibration"},
    {"knock_roll", "knock_roll=DEG: the camera rolled on its mount since calibration"},
    {"knock_x", "knock_x=MM: the camera moved right on its mount since calibration"},
    {"knock_y", "knock_y=MM: the camera moved down on its mount since calibration"},
    {"knock_z", "knock_z=MM: the camera moved forward on its mount since calibration"},
    {"exposure", "exposure=MS: exposure time; the wall moves during it (motion blur)"},
    {"readout", "readout=MS: rolling shutter, first row to last row"},
    {"time_samples", "time_samples=N: moments sampled over the exposure (default 8)"},
    {"drop", "drop=F: fraction of frames dropped"},
    {"jitter", "jitter=MS: timestamp jitter (standard deviation)"},
    {"dlp", "dlp[=HZ]: DLP colour sequence, colour cycles per second (default 120), drifting 0.37 Hz against the camera"},
    {"dlp_green", "dlp_green=DUTY: the green field's share of the cycle (default 0.4)"},
    {"dlp_drift", "dlp_drift=HZ: beat of the projector's cycle against the camera"},
    {"contrast", "contrast=N: projector full-on / full-off (black level 1/N)"},
    {"green_leak", "green_leak=F: the green primary leaks F into red and blue"},
    {"bayer", "bayer: RGGB mosaic and bilinear demosaic"},
    {"photon", "photon[=E]: photon noise at a full well of E electrons (default 6000)"},
    {"read_noise", "read_noise=E: read noise, electrons (default 4 with photon)"},
    {"black", "black=F: residual black level, fraction of full scale"},
    {"tone", "tone=gamma|srgb|filmic: tone curve"},
    {"chroma", "chroma=full|yuyv|nv12: chroma subsampling as delivered"},
    {"jpeg", "jpeg[=Q]: MJPEG at quality Q (default 70)"},
    {"ae", "ae[=drift|chase|locked]: auto exposure (default drift)"},
    {"awb", "awb[=drift|chase|locked]: auto white balance (default drift)"},
    {"hot", "hot[=F]: fraction of hot pixels (default 0.0005)"},
    {"vignetting", "vignetting[=F]: lens vignetting, light lost at the corners (default 0.3)"},
    {"noise", "noise=SIGMA: Gaussian noise after the tone curve, grey levels"},
    {"wall", "wall=plain|brick|wallpaper: wall texture"},
    {"poster", "poster: a green poster on the wall under the picture's right side"},
    {"green_content", "green_content: content green up to the frame's inner edge"},
    {"hand", "hand[=M/S]: a hand crossing the picture, 0.5 m in front of the wall (default 1.2 m/s)"},
    {"wall_edge", "wall_edge[=X]: the wall ends at x = X m (default 0.55), a recess 0.7 m deeper beyond"},
    {"ambient", "ambient=R: room light on the wall, R times the projector's full green (the exposure set for it)"},
};

const std::map<std::string, std::string>& presets() {
    static const std::map<std::string, std::string> kPresets = {
        // A UVC webcam delivering MJPEG with its automatic controls on.
        {"webcam", "bayer,photon=6000,read_noise=4,tone=srgb,vignetting=0.3,ae=drift,awb=drift,jpeg=70,hot,noise=0"},
        // A Raspberry Pi camera module through libcamera: rolling shutter,
        // YUV420, an ISP tone curve, auto exposure chasing the scene.
        {"picam", "bayer,photon=9000,read_noise=3,tone=filmic,chroma=nv12,exposure=12,readout=28,vignetting=0.35,ae=chase,noise=0"},
        // A short exposure against a DLP projector, rolling shutter: bands.
        {"dlp_short", "dlp,exposure=4,readout=28,contrast=400,green_leak=0.08"},
    };
    return kPresets;
}

bool isKnown(const std::string& name) {
    for (const auto& k : kKnown)
        if (name == k.name) return true;
    return false;
}

double number(const std::string& name, const std::string& value) {
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(value.c_str(), &end);
    if (value.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(v))
        throw std::invalid_argument("effect " + name + ": expected a number, got '" + value + "'");
    return v;
}

double inRange(const std::string& name, const std::string& value, double lo, double hi) {
    const double v = number(name, value);
    if (v < lo || v > hi)
        throw std::invalid_argument("effect " + name + ": must be " + std::to_string(lo) + " .. " + std::to_string(hi) +
                                    ", got '" + value + "'");
    return v;
}

AutoControl control(const std::string& name, const std::string& value) {
    if (value.empty() || value == "drift") return AutoControl::Drift;
    if (value == "chase") return AutoControl::Chase;
    if (value == "locked") return AutoControl::Locked;
    throw std::invalid_argument("effect " + name + ": expected drift, chase or locked, got '" + value + "'");
}

void applyGeometry(Geometry& g, const std::string& name, const std::string& value) {
    if (name == "size") {
        const auto x = value.find('x');
        if (x == std::string::npos) throw std::invalid_argument("effect size: expected WxH, got '" + value + "'");
        const double w = inRange(name, value.substr(0, x), 16, 8192), h = inRange(name, value.substr(x + 1), 16, 8192);
        if (w != std::floor(w) || h != std::floor(h) || static_cast<int>(w) % 2 || static_cast<int>(h) % 2)
            throw std::invalid_argument("effect size: width and height must be even integers, got '" + value + "'");
        g.cameraWidth = static_cast<int>(w);
        g.cameraHeight = static_cast<int>(h);
    } else if (name == "fov") g.hfovDeg = inRange(name, value, 10, 150);
    else if (name == "k1") g.k1 = inRange(name, value, -1, 1);
    else if (name == "k2") g.k2 = inRange(name, value, -1, 1);
    else if (name == "offset") g.offsetPercent = inRange(name, value, 0, 100);
    else if (name == "baseline") g.baselineM = inRange(name, value, 0.005, 1);
    else if (name == "turn") g.cameraTurnDeg = inRange(name, value, -60, 60);
    else if (name == "distance") g.distanceM = inRange(name, value, 0.2, 20);
    else if (name == "yaw") g.yawDeg = inRange(name, value, -75, 75);
    else if (name == "pitch") g.pitchDeg = inRange(name, value, -60, 60);
    else if (name == "frame_px") g.frameCameraPx = inRange(name, value, 0.3, 100);
    else if (name == "green_px") g.greenFramePx = static_cast<int>(inRange(name, value, 1, 100));
    // Pitch up is a turn about -x (y points down); yaw right about +y.
    else if (name == "knock_pitch") g.knockDeg.x() = -inRange(name, value, -10, 10);
    else if (name == "knock_yaw") g.knockDeg.y() = inRange(name, value, -10, 10);
    else if (name == "knock_roll") g.knockDeg.z() = inRange(name, value, -10, 10);
    else if (name == "knock_x") g.knockMm.x() = inRange(name, value, -50, 50);
    else if (name == "knock_y") g.knockMm.y() = inRange(name, value, -50, 50);
    else if (name == "knock_z") g.knockMm.z() = inRange(name, value, -50, 50);
}

bool isGeometry(const std::string& name) {
    static const char* const kNames[] = {"size", "fov", "k1", "k2", "offset", "baseline", "turn",
                                         "distance", "yaw", "pitch", "frame_px", "green_px",
                                         "knock_yaw", "knock_pitch", "knock_roll", "knock_x", "knock_y", "knock_z"};
    for (const char* n : kNames)
        if (name == n) return true;
    return false;
}

// The content stretched to fill the inside of the frame and painted green
// up to its edges: a broad band down the left, one along the bottom, and a
// green ramp down the right.
cv::Mat greenToTheEdge(const cv::Mat& content, int width, int height) {
    cv::Mat out;
    cv::resize(content, out, cv::Size(width, height), 0, 0, cv::INTER_AREA);
    const int w = out.cols, h = out.rows;
    cv::rectangle(out, cv::Rect(0, 0, w / 12, h), cv::Scalar(20, 230, 20), cv::FILLED);
    cv::rectangle(out, cv::Rect(0, h - h / 10, w, h / 10), cv::Scalar(0, 190, 0), cv::FILLED);
    for (int x = w - w / 16; x < w; ++x) {
        const int g = 120 + 135 * (x - (w - w / 16)) / (w / 16);
        cv::line(out, {x, 0}, {x, h - 1}, cv::Scalar(0, g, 0));
    }
    return out;
}

}  // namespace

EffectList parseEffects(const std::string& spec) {
    EffectList out;
    size_t start = 0;
    while (start <= spec.size()) {
        const size_t comma = spec.find(',', start);
        std::string item = spec.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
        start = comma == std::string::npos ? spec.size() + 1 : comma + 1;
        while (!item.empty() && item.front() == ' ') item.erase(item.begin());
        while (!item.empty() && item.back() == ' ') item.pop_back();
        if (item.empty()) continue;
        const size_t eq = item.find('=');
        const std::string name = item.substr(0, eq), value = eq == std::string::npos ? "" : item.substr(eq + 1);
        if (const auto p = presets().find(name); p != presets().end()) {
            if (!value.empty()) throw std::invalid_argument("effect preset " + name + " takes no value");
            EffectList expanded = parseEffects(p->second);
            out.effects.insert(out.effects.end(), expanded.effects.begin(), expanded.effects.end());
            continue;
        }
        if (!isKnown(name)) throw std::invalid_argument("unknown effect '" + name + "' (keystone-tool sim --help lists them)");
        if (isGeometry(name)) {
            if (value.empty()) throw std::invalid_argument("effect " + name + " needs a value");
            applyGeometry(out.geometry, name, value);
        } else {
            out.effects.emplace_back(name, value);
        }
    }
    return out;
}

vision::ProCamPair makePair(int cameraWidth, int cameraHeight, const Geometry& g) {
    const int w = g.cameraWidth.value_or(cameraWidth), h = g.cameraHeight.value_or(cameraHeight);
    vision::ProCamPair pair = defaultPair(w, h);
    if (g.hfovDeg) {
        const double f = 0.5 * w / std::tan(0.5 * *g.hfovDeg * kDeg);
        pair.camera.K(0, 0) = pair.camera.K(1, 1) = f;
    }
    if (g.k1) pair.camera.distortion.k1 = *g.k1;
    if (g.k2) pair.camera.distortion.k2 = *g.k2;
    if (g.offsetPercent) pair.projector.K(1, 2) = 0.5 * (pair.projector.height - 1) + *g.offsetPercent / 100.0 * 0.5 * pair.projector.height;
    const double baseline = g.baselineM.value_or(0.060);
    // As defaultPair: the camera tilted to the picture's middle row, the
    // projector to its right, toed in to cross the views at 1.72 m.
    const double pitch = std::atan((pair.projector.K(1, 2) - 0.5 * (pair.projector.height - 1)) / pair.projector.K(1, 1));
    const double toeIn = std::atan(baseline / 1.72);
    Eigen::Matrix3d R = (Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(toeIn, Eigen::Vector3d::UnitY()))
                            .toRotationMatrix();
    if (g.cameraTurnDeg) {
        // The camera turned right by theta: its coordinates rotate by -theta,
        // X_c' = Rc X_c, so X_p = R Rc^T X_c' + t.
        const Eigen::Matrix3d Rc = Eigen::AngleAxisd(-*g.cameraTurnDeg * kDeg, Eigen::Vector3d::UnitY()).toRotationMatrix();
        R = R * Rc.transpose();
    }
    pair.R = R;
    pair.t = Eigen::Vector3d(-baseline, 0.004, -0.002);
    return pair;
}

void applyEffects(Scenario& scene, const std::string& spec) {
    const EffectList list = parseEffects(spec);
    const Geometry& g = list.geometry;
    if (g.changesPair() || g.distanceM || g.yawDeg || g.pitchDeg || g.frameCameraPx || g.greenFramePx || g.knocked())
        throw std::invalid_argument("geometry knobs (" + spec + ") must be given when the scenario is made");
    applyEffects(scene, list.effects);
    if (!scene.effects.empty()) scene.effects += ",";
    scene.effects += spec;
}

void applyEffects(Scenario& scene, const std::vector<std::pair<std::string, std::string>>& effects) {
    RigOptics optics = scene.rig.optics();
    WallLook look = scene.rig.look();
    SensorModel& s = optics.sensor;
    double drop = 0, jitter = 0;
    bool timing = false;
    for (const auto& [name, value] : effects) {
        const auto opt = [&](double dflt) { return value.empty() ? dflt : number(name, value); };
        if (name == "exposure") optics.exposureMs = inRange(name, value, 0, 1000);
        else if (name == "readout") optics.readoutMs = inRange(name, value, 0, 1000);
        else if (name == "time_samples") optics.timeSamples = static_cast<int>(inRange(name, value, 1, 64));
        else if (name == "drop") drop = inRange(name, value, 0, 0.9), timing = true;
        else if (name == "jitter") jitter = inRange(name, value, 0, 1000), timing = true;
        else if (name == "dlp") {
            optics.dlp.enabled = true;
            optics.dlp.cycleHz = opt(120);
            if (!(optics.dlp.cycleHz > 0)) throw std::invalid_argument("effect dlp: the rate must be positive");
            if (optics.dlp.driftHz == 0) optics.dlp.driftHz = 0.37;
        } else if (name == "dlp_green") {
            const double gd = inRange(name, value, 0.05, 0.9);
            optics.dlp.greenDuty = gd;
            optics.dlp.redDuty = optics.dlp.blueDuty = 0.5 * (1 - gd);
        } else if (name == "dlp_drift") optics.dlp.driftHz = number(name, value);
        else if (name == "contrast") optics.projectorLight.contrast = inRange(name, value, 2, 1e6);
        else if (name == "green_leak") optics.projectorLight.primaries = impureGreenPrimaries(inRange(name, value, 0, 0.5));
        else if (name == "bayer") s.bayer = true;
        else if (name == "photon") {
            s.fullWellElectrons = opt(6000);
            if (s.readNoiseElectrons == 0) s.readNoiseElectrons = 4;
        } else if (name == "read_noise") s.readNoiseElectrons = inRange(name, value, 0, 1000);
        else if (name == "black") s.blackLevel = inRange(name, value, 0, 0.5);
        else if (name == "tone") {
            if (value == "gamma") s.tone = ToneCurve::Gamma;
            else if (value == "srgb") s.tone = ToneCurve::Srgb;
            else if (value == "filmic") s.tone = ToneCurve::Filmic;
            else throw std::invalid_argument("effect tone: expected gamma, srgb or filmic, got '" + value + "'");
        } else if (name == "chroma") {
            if (value == "full") s.chroma = ChromaFormat::Full;
            else if (value == "yuyv") s.chroma = ChromaFormat::Yuyv422;
            else if (value == "nv12") s.chroma = ChromaFormat::Nv12;
            else throw std::invalid_argument("effect chroma: expected full, yuyv or nv12, got '" + value + "'");
        } else if (name == "jpeg") s.jpegQuality = static_cast<int>(value.empty() ? 70 : inRange(name, value, 1, 100));
        else if (name == "ae") s.exposure = control(name, value);
        else if (name == "awb") s.whiteBalance = control(name, value);
        else if (name == "hot") s.hotPixelFraction = value.empty() ? 5e-4 : inRange(name, value, 0, 0.1);
        else if (name == "vignetting") s.lensVignetting = value.empty() ? 0.3 : inRange(name, value, 0, 0.9);
        else if (name == "noise") optics.noiseSigma = inRange(name, value, 0, 100);
        else if (name == "wall") {
            if (value == "plain") look.pattern = WallPattern::Plain;
            else if (value == "brick") look.pattern = WallPattern::Brick;
            else if (value == "wallpaper") look.pattern = WallPattern::Wallpaper;
            else throw std::invalid_argument("effect wall: expected plain, brick or wallpaper, got '" + value + "'");
        } else if (name == "poster") look.greenPoster = true;
        else if (name == "green_content") {
            const auto& p = scene.rig.pair().projector;
            scene.content = greenToTheEdge(scene.content, p.width - 2 * scene.greenFramePx, p.height - 2 * scene.greenFramePx);
        }
        else if (name == "hand") {
            look.hand.enabled = true;
            look.hand.speed = opt(1.2);
            // Starting out of view, it crosses the picture a third of the way in.
            const double duration = scene.frameCount() / scene.frameRate;
            look.hand.startX = -0.2 - look.hand.speed * duration / 3;
        } else if (name == "wall_edge") {
            look.edge.enabled = true;
            look.edge.x = opt(0.55);
        } else if (name == "ambient") {
            // Room light adds to the projector's on the sensor; the exposure
            // is set for the room (a camera's auto exposure, or a user who
            // locks it in that light), so that the brightest the wall gets,
            // under both at full, lands where it does in the nominal room
            // instead of past full scale: nothing saturates but what would
            // exceed it there too (a specular glint, not the wall).
            const double before = optics.ambient;
            optics.ambient = inRange(name, value, 0, 100) * optics.projectorGain;
            s.exposureGain *= (before + optics.projectorGain) / (optics.ambient + optics.projectorGain);
        }
        else throw std::invalid_argument("effect " + name + " must be given when the scenario is made");
    }
    scene.rig = scene.rig.withOptics(optics).withLook(look);
    if (timing) setCaptureTiming(scene, drop, jitter, scene.seed);
}

std::string effectsHelp() {
    std::string out;
    for (const auto& k : kKnown) out += std::string("  ") + k.help + "\n";
    for (const auto& [name, spec] : presets()) out += "  " + name + ": preset = " + spec + "\n";
    return out;
}

}  // namespace keystone::sim
