#pragma once

#include <opencv2/core/mat.hpp>

namespace geomr {

/// The thresholds of GeoMR's one edge-alignment measure (docs/design.md section 3, "edge-alignment
/// check"). Constants, not options: numbers measured with them stay comparable.
struct EdgeAlignmentDefinition {
  static constexpr float kJumpBase = 0.05f;       ///< metres
  static constexpr float kJumpPerMetre = 0.03f;   ///< share of the nearer depth
  static constexpr double kCannyLow = 50.0;       ///< grey levels (8-bit)
  static constexpr double kCannyHigh = 150.0;     ///< grey levels (8-bit)
  static constexpr int kBlurSize = 5;             ///< pixels, Gaussian kernel (sigma from size)
  static constexpr float kMaxDistancePx = 20.0f;  ///< distances are clipped here
};

/// Whether a neighbour of depth `zNeighbour` lies behind the valid depth `z` (metres) by more than
/// the measure's jump, 5 cm + 3 % of `z`: `z` is then on an occluding contour. False for an
/// invalid neighbour (0).
inline bool isOccludingJump(float z, float zNeighbour) {
  return zNeighbour > 0.0f && zNeighbour - z > EdgeAlignmentDefinition::kJumpBase +
                                                   EdgeAlignmentDefinition::kJumpPerMetre * z;
}

/// How well depth discontinuities line up with colour edges.
struct EdgeAlignment {
  /// Mean distance (pixels) from occluding-contour pixels to the nearest colour edge, each
  /// clipped at EdgeAlignmentDefinition::kMaxDistancePx; NaN when there is no contour pixel.
  double meanDistancePx = 0.0;
  int edgePixels = 0;  ///< occluding-contour pixels measured
};

/// The occluding contours of `depth` (CV_32FC1 metres, 0 invalid): CV_8UC1, 255 at each valid
/// pixel with a valid 4-neighbour farther by more than 5 cm + 3 % of the pixel's depth (the nearer
/// side of the jump), 0 elsewhere. An invalid neighbour is no jump. Throws PreconditionError on
/// another type or an empty image.
cv::Mat occludingContours(const cv::Mat& depth);

/// Distance (pixels, CV_32FC1, clipped at 20) from each pixel to the nearest colour edge: Canny
/// (50, 150) on the grey image after a 5 x 5 Gaussian blur. `colorRgb`: CV_8UC3 RGB. Every pixel
/// is 20 when the image has no edge. Throws PreconditionError on another type or an empty image.
cv::Mat colorEdgeDistance(const cv::Mat& colorRgb);

/// The measure over the contour pixels (`contours` != 0, CV_8UC1) of an edge distance map from
/// colorEdgeDistance() of the same size. Throws PreconditionError on other types or sizes.
EdgeAlignment contourAlignment(const cv::Mat& contours, const cv::Mat& edgeDistance);

/// The edge-alignment measure of depth and colour in one pixel grid (docs/design.md section 3):
/// contourAlignment(occludingContours(depth), colorEdgeDistance(colorRgb)). `depth`: CV_32FC1
/// metres (0 invalid); `colorRgb`: CV_8UC3 of the same size. Throws PreconditionError on other
/// types or sizes.
EdgeAlignment measureEdgeAlignment(const cv::Mat& depth, const cv::Mat& colorRgb);

}  // namespace geomr
