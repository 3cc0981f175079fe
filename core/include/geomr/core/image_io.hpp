#pragma once

#include <string>

#include <opencv2/core/mat.hpp>

namespace geomr {

/// Reads a colour image as CV_8UC3 in RGB order. Throws InputError naming the file when it is
/// missing, unreadable or truncated.
cv::Mat readColorImage(const std::string& path);

/// Reads a single-channel 16-bit depth image (PNG or PGM) as stored (CV_16UC1). Throws InputError
/// naming the file when it is missing, unreadable, truncated or not 16-bit single channel.
cv::Mat readDepthImage16(const std::string& path);

/// Reads a float image (OpenEXR, Radiance .hdr) as stored, as CV_32FC1 or CV_32FC3 with three
/// channels in the file's R, G, B order (the inverse of writeImageAtomic with `rgb`). Enables
/// OpenCV's EXR codec in-process (OPENCV_IO_ENABLE_OPENEXR). Throws InputError naming the file
/// when it is missing, unreadable or not float with 1 or 3 channels.
cv::Mat readFloatImage(const std::string& path);

/// Writes an image atomically: to a temporary file beside `path`, then renamed over it, so an
/// interrupted run never leaves a half-written file. `rgb` images (CV_8UC3, CV_32FC3) are
/// converted to the BGR order OpenCV files expect. Throws InputError when writing fails.
void writeImageAtomic(const std::string& path, const cv::Mat& image, bool rgb = true);

/// Writes text atomically (temporary file, then rename). Throws InputError when writing fails.
void writeTextAtomic(const std::string& path, const std::string& text);

}  // namespace geomr
