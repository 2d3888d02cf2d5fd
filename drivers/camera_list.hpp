// The cameras present, of both kinds, for `keystoned --list-cameras`: what
// `cam -l` and `v4l2-ctl --list-devices --list-formats-ext` would say,
// reduced to what a configuration needs (id, driver, formats, sizes).
#pragma once

#include <string>
#include <vector>

namespace keystone::drivers {

struct CameraFormat {
    std::string name;                // "YUYV", "NV12", "MJPG", ...
    std::vector<std::string> sizes;  // "640x480", or a range "16x16-4096x2160"
};

struct CameraInfo {
    std::string kind;    // "v4l2" or "libcamera"
    std::string id;      // what camera.device (v4l2) or camera.id (libcamera) takes
    std::string driver;  // V4L2: driver and card; libcamera: model or pipeline
    std::vector<CameraFormat> formats;
    bool usable = true;  // a V4L2 node that is not a capture device is listed, unusable
    std::string note;
};

// V4L2 capture nodes (VIDIOC_QUERYCAP, ENUM_FMT, ENUM_FRAMESIZES); every
// /dev/video* node is listed, those that cannot capture with a note.
std::vector<CameraInfo> listV4l2Cameras();
// libcamera's cameras (a CameraManager started for the listing); empty
// when built without libcamera. `problem` says why nothing could be listed.
std::vector<CameraInfo> listLibcameraCameras(std::string* problem);
// The listing as printed: one block per camera.
std::string formatCameraList(const std::vector<CameraInfo>& cameras);

}  // namespace keystone::drivers
