#pragma once
// Isolated outlier pixels along occlusion edges of a composite (issue 17 section 6): speckles that
// the renderer leaves where virtual objects meet the camera image. A pixel is an outlier when one
// of its channels differs from the 3 x 3 median of the composite (that channel, edges replicated)
// by more than `thresholdLevels` display levels, and it counts when it lies within
// `bandRadiusPx` of the virtual mask's edge: its (2 r + 1)^2 window holds both mask and non-mask
// pixels. Given the camera image, a pixel that is an outlier there too (the camera's own texture,
// e.g. print on a magazine, which the composite shows as it was) is the camera's, not a speckle
// the renderer made, and is counted apart. Used by `geomr render --stats` and `geomr demo`
// (per_frame[].edge_outliers) and by tests/apps/test_demo_edges_cli.cpp.

#include <cstddef>

#include <opencv2/core/mat.hpp>

namespace geomr {

struct EdgeOutlierOptions {
  int thresholdLevels = 60;  ///< 8-bit display levels (60/255), compared per channel
  int bandRadiusPx = 3;      ///< pixels (Chebyshev distance) either side of the mask's edge
  /// Throws PreconditionError unless 0 <= thresholdLevels < 255 and bandRadiusPx >= 1.
  void validate() const;
};

struct EdgeOutliers {
  std::size_t count = 0;        ///< outliers within the band (the renderer's, given the camera)
  std::size_t cameraCount = 0;  ///< outliers within the band that are the camera image's too
  std::size_t bandPixels = 0;   ///< pixels within the band
  cv::Mat outliers;             ///< CV_8UC1, 255 at the counted outliers
};

/// `composite`: CV_8UC3 display image; `virtualMask`: CV_8UC1 of the same size, non-zero where a
/// virtual object covers the pixel (RenderOutput::virtualMask); `camera` (optional, CV_8UC3 of
/// the same size): the camera image the composite was made from. Throws PreconditionError on
/// other types or sizes.
EdgeOutliers countEdgeOutliers(const cv::Mat& composite, const cv::Mat& virtualMask,
                               const EdgeOutlierOptions& options = {},
                               const cv::Mat& camera = cv::Mat());

}  // namespace geomr
