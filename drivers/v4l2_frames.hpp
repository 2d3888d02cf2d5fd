// The per-buffer work of the V4L2 source, apart from any device so that
// tests can feed it buffers: the pixel formats it reads, their conversion
// to BGR, and where a frame's time comes from.
#pragma once

#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace keystone::drivers {

// The capture formats the source reads, in the order "auto" tries them:
// the ones converted with a table lookup first, JPEG (a decode) last.
// V4L2 fourccs.
std::vector<uint32_t> v4l2Formats(const std::string& pixelFormat);
// "yuyv", "nv12", "grey", "mjpeg"; empty for a format the source does not read.
std::string v4l2FormatName(uint32_t fourcc);
// The shortest line a format can have at this width (bytes).
int minBytesPerLine(uint32_t fourcc, int width);

// What became of one filled buffer.
enum class BufferResult {
    Converted,  // out holds the BGR frame
    Empty,      // the driver filled nothing (bytesused 0 where a payload is due)
    Short,      // fewer bytes than the format needs: a torn frame
    Undecodable // a JPEG that does not decode
};

// Converts one buffer of `bytesUsed` bytes (the driver's payload; 0 for
// uncompressed formats means "the whole image", as the V4L2 spec allows
// drivers to report) to BGR8 in `out`. Never throws on bad data: a torn or
// empty buffer is a result, not an error.
BufferResult convertBuffer(uint32_t fourcc, const uint8_t* data, size_t bytesUsed, size_t length, int width,
                           int height, int bytesPerLine, cv::Mat* out);

// A buffer's time in seconds on CLOCK_MONOTONIC: the driver's timestamp
// when its flags say it is monotonic (taken when the frame was captured,
// not when the loop got round to it), else `receivedSeconds`. `fromDriver`
// says which.
double v4l2BufferSeconds(uint32_t flags, int64_t tvSec, int64_t tvUsec, double receivedSeconds, bool* fromDriver);

}  // namespace keystone::drivers
