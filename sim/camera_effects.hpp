// The camera after the lens: sensor and ISP, as a camera module or a USB
// webcam delivers its frames. Everything acts on linear light up to the tone
// curve (lens vignetting, exposure and white-balance gains, the Bayer mosaic,
// photon and read noise, hot pixels, the black level, demosaicing); the
// tone curve makes 8-bit values, and chroma subsampling and JPEG act on
// those, as in a real pipeline. Every part is off by default: the rig then
// encodes with its plain gamma and Gaussian noise, as it always has.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>

namespace keystone::sim {

enum class ToneCurve {
    Gamma,   // v^(1 / gamma), the rig's gamma
    Srgb,    // the sRGB curve (linear toe, 2.4 power)
    Filmic,  // sRGB with an S-shaped contrast boost and a soft shoulder, as ISPs tune it
};

enum class ChromaFormat {
    Full,     // BGR as rendered
    Yuyv422,  // YUYV: chroma averaged over pixel pairs along the row (UVC webcams)
    Nv12,     // NV12: chroma averaged over 2x2 blocks (libcamera's YUV420, MJPEG)
};

enum class AutoControl {
    Locked,  // fixed
    Drift,   // slow wander of a few percent, as an unlocked control settles and hunts
    Chase,   // follows the content (exposure: the mean level; white balance: grey world)
};

struct SensorModel {
    double exposureGain = 1;    // the exposure set (locked), relative to the rig's nominal
    double lensVignetting = 0;  // fraction of light lost at the image corners (1 - v r^2, r = 1 at a corner)
    AutoControl exposure = AutoControl::Locked;
    double exposureDrift = 0.15;   // amplitude of the drift, fraction
    double exposureTarget = 0.18;  // Chase: the linear mean it steers to
    AutoControl whiteBalance = AutoControl::Locked;
    double whiteBalanceDrift = 0.06;  // amplitude of the drift of the R and B gains, fraction
    bool bayer = false;               // RGGB colour filter array and OpenCV's bilinear demosaic
    double fullWellElectrons = 0;     // > 0: photon noise, linear 1.0 being this many electrons
    double readNoiseElectrons = 0;    // read noise, electrons (with fullWellElectrons)
    double blackLevel = 0;            // residual pedestal the ISP leaves, fraction of full scale
    double hotPixelFraction = 0;      // fixed pixels with a high dark current
    ToneCurve tone = ToneCurve::Gamma;
    ChromaFormat chroma = ChromaFormat::Full;
    int jpegQuality = 0;  // 1..100: the frame goes through JPEG (4:2:0) at this quality; 0: off

    // Whether anything here differs from the plain gamma-and-noise camera.
    bool active() const {
        return exposureGain != 1 || lensVignetting > 0 || exposure != AutoControl::Locked || whiteBalance != AutoControl::Locked || bayer ||
               fullWellElectrons > 0 || blackLevel > 0 || hotPixelFraction > 0 || tone != ToneCurve::Gamma ||
               chroma != ChromaFormat::Full || jpegQuality > 0;
    }
};

struct DevelopInput {
    double gamma = 2.2;       // for ToneCurve::Gamma
    double noiseSigma = 0;    // Gaussian noise after the tone curve, grey levels (the rig's plain noise)
    double time = 0;          // frame time, seconds: drives the drifting controls
    uint64_t frameSeed = 1;   // this frame's noise
    uint64_t sensorSeed = 1;  // fixed per camera: hot pixels, drift phases
};

// Linear BGR light (CV_32FC3, 1.0 = the level the tone curve maps to 255 at
// unit gain) to the 8-bit BGR frame the camera delivers.
cv::Mat developFrame(const cv::Mat& linear, const SensorModel& sensor, const DevelopInput& in);

// The 8-bit stages on their own (used by developFrame; public for tests and
// for applying them to recorded frames).
cv::Mat subsampleChroma(const cv::Mat& bgr, ChromaFormat format);
cv::Mat jpegRoundTrip(const cv::Mat& bgr, int quality);
float toneEncode(ToneCurve curve, double gamma, float linear);

// Blockiness of an 8-bit image: the mean absolute step across 8-pixel block
// boundaries over the mean step elsewhere (about 1 for an image without
// block artefacts), on the luma.
double blockiness(const cv::Mat& bgr);

}  // namespace keystone::sim
