#pragma once
// The image contract of GeoMR's functions: one check of an image argument's type and size,
// with one message format. Images passed in memory are the caller's responsibility, so a
// mismatch is a PreconditionError (core/error.hpp); readers of files check what they decode
// themselves and throw InputError naming the file.

#include <string>
#include <string_view>

#include <opencv2/core/mat.hpp>

namespace geomr {

/// "CV_32FC1 640 x 480", or "an empty image".
std::string describeImage(const cv::Mat& image);

/// Throws PreconditionError "WHO: WHAT must be TYPE of W x H, got ..." unless `image` is
/// non-empty, of `type` (e.g. CV_32FC1) and, when `size` is not empty, of `size`.
void requireImage(const cv::Mat& image, int type, cv::Size size, std::string_view who,
                  std::string_view what = "the image");
/// The same for any non-empty size.
inline void requireImage(const cv::Mat& image, int type, std::string_view who,
                         std::string_view what = "the image") {
  requireImage(image, type, cv::Size(), who, what);
}
/// The same, but an empty image passes (optional inputs such as masks).
void requireOptionalImage(const cv::Mat& image, int type, cv::Size size, std::string_view who,
                          std::string_view what);

}  // namespace geomr
