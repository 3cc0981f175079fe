// Isolated outlier pixels along occlusion edges (issue 17 section 6).

#include "geomr/lighting/edge_outliers.hpp"

#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

void EdgeOutlierOptions::validate() const {
  if (thresholdLevels < 0 || thresholdLevels >= 255) {
    throw PreconditionError("EdgeOutlierOptions: thresholdLevels must be in [0, 255)");
  }
  if (bandRadiusPx < 1) throw PreconditionError("EdgeOutlierOptions: bandRadiusPx must be >= 1");
}

namespace {

/// 255 where a channel of `image` (CV_8UC3) differs from its 3 x 3 median by more than
/// `threshold` levels.
cv::Mat medianOutliers(const cv::Mat& image, int threshold) {
  cv::Mat median, difference;
  cv::medianBlur(image, median, 3);
  cv::absdiff(image, median, difference);
  cv::Mat channels[3];
  cv::split(difference, channels);
  return cv::max(cv::max(channels[0], channels[1]), channels[2]) > threshold;
}

}  // namespace

EdgeOutliers countEdgeOutliers(const cv::Mat& composite, const cv::Mat& virtualMask,
                               const EdgeOutlierOptions& options, const cv::Mat& camera) {
  options.validate();
  constexpr const char* who = "countEdgeOutliers";
  requireImage(composite, CV_8UC3, who, "composite");
  requireImage(virtualMask, CV_8UC1, composite.size(), who, "virtual mask");
  requireOptionalImage(camera, CV_8UC3, composite.size(), who, "camera image");
  // The band: windows that see both sides of the mask (pixels outside the image take no side).
  const cv::Mat mask = virtualMask != 0;
  const int side = 2 * options.bandRadiusPx + 1;
  const cv::Mat window = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(side, side));
  cv::Mat grown, shrunk;
  cv::dilate(mask, grown, window);
  cv::erode(mask, shrunk, window);
  const cv::Mat band = grown != shrunk;
  EdgeOutliers out;
  out.outliers = medianOutliers(composite, options.thresholdLevels) & band;
  if (!camera.empty()) {
    const cv::Mat cameras = out.outliers & medianOutliers(camera, options.thresholdLevels);
    out.cameraCount = static_cast<std::size_t>(cv::countNonZero(cameras));
    out.outliers &= ~cameras;
  }
  out.count = static_cast<std::size_t>(cv::countNonZero(out.outliers));
  out.bandPixels = static_cast<std::size_t>(cv::countNonZero(band));
  return out;
}

}  // namespace geomr
