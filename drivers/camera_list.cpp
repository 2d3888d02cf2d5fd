#include "drivers/camera_list.hpp"
#include "drivers/v4l2_ioctl.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "drivers/unique_fd.hpp"
#ifdef KEYSTONE_HAVE_V4L2
#include "drivers/v4l2_source.hpp"
#endif

namespace keystone::drivers {

#ifdef KEYSTONE_HAVE_V4L2
namespace {

std::string fourcc(uint32_t f) {
    std::string s;
    for (int i = 0; i < 4; ++i) {
        const char c = static_cast<char>((f >> (8 * i)) & 0xff);
        if (c != ' ' && c != 0) s += c;
    }
    return s;
}

std::string size(uint32_t w, uint32_t h) { return std::to_string(w) + "x" + std::to_string(h); }

std::vector<std::string> frameSizes(int fd, uint32_t format) {
    std::vector<std::string> out;
    v4l2_frmsizeenum e{};
    e.pixel_format = format;
    for (e.index = 0; xioctl(fd, VIDIOC_ENUM_FRAMESIZES, &e) == 0; ++e.index) {
        if (e.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
            out.push_back(size(e.discrete.width, e.discrete.height));
        } else {
            out.push_back(size(e.stepwise.min_width, e.stepwise.min_height) + "-" +
                          size(e.stepwise.max_width, e.stepwise.max_height));
            break;
        }
    }
    return out;
}

}  // namespace

std::vector<CameraInfo> listV4l2Cameras() {
    std::vector<CameraInfo> out;
    for (const auto& node : listVideoDevices()) {
        CameraInfo info;
        info.kind = "v4l2";
        info.id = node;
        UniqueFd fd(::open(node.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
        if (!fd) {
            info.usable = false;
            info.note = std::strerror(errno);
            out.push_back(info);
            continue;
        }
        v4l2_capability cap{};
        if (xioctl(fd.get(), VIDIOC_QUERYCAP, &cap) < 0) {
            info.usable = false;
            info.note = std::string("VIDIOC_QUERYCAP: ") + std::strerror(errno);
            out.push_back(info);
            continue;
        }
        info.driver = std::string(reinterpret_cast<const char*>(cap.driver)) + " (" +
                      reinterpret_cast<const char*>(cap.card) + ")";
        // A UVC camera has a metadata node beside its capture node, vivid
        // an output node: listed, marked.
        const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
        if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
            info.usable = false;
            info.note = (caps & V4L2_CAP_META_CAPTURE) ? "metadata node" : (caps & V4L2_CAP_VIDEO_OUTPUT) ? "output node"
                                                                                                           : "not a capture node";
            out.push_back(info);
            continue;
        }
        v4l2_fmtdesc d{};
        d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        for (d.index = 0; xioctl(fd.get(), VIDIOC_ENUM_FMT, &d) == 0; ++d.index)
            info.formats.push_back({fourcc(d.pixelformat), frameSizes(fd.get(), d.pixelformat)});
        out.push_back(info);
    }
    return out;
}
#else
std::vector<CameraInfo> listV4l2Cameras() { return {}; }
#endif

#ifndef KEYSTONE_HAVE_LIBCAMERA
std::vector<CameraInfo> listLibcameraCameras(std::string* problem) {
    *problem = "built without libcamera (KEYSTONE_LIBCAMERA=OFF)";
    return {};
}
#endif

std::string formatCameraList(const std::vector<CameraInfo>& cameras) {
    std::string s;
    for (const auto& c : cameras) {
        s += c.kind + " " + c.id;
        if (!c.driver.empty()) s += ": " + c.driver;
        if (!c.usable) s += " [" + c.note + "]";
        s += "\n";
        for (const auto& f : c.formats) {
            s += "    " + f.name + ":";
            for (const auto& z : f.sizes) s += " " + z;
            s += "\n";
        }
    }
    return s;
}

}  // namespace keystone::drivers
