#pragma once

#include <opencv2/core/mat.hpp>

namespace geomr {

/// Options of refineDepthEdges() (docs/design.md section 3, step 2b).
struct EdgeRefinementOptions {
  /// Pixels: the farthest a depth boundary moves along a row or column to reach a colour edge.
  int radius = 8;
  /// Pixels: invalid pixels (holes, depth shadow) between the two sides of a jump that still make
  /// one discontinuity; the boundary may move into them.
  int maxGap = 8;
  /// The weakest colour edge a boundary snaps to: grey-level difference across the edge,
  /// weighted 1-2-1 along it (the units of a 3 x 3 Sobel, hence of Canny's thresholds).
  float minGradient = 80.0f;

  void validate()
      const;  ///< throws PreconditionError unless radius >= 1, maxGap >= 0, minGradient > 0
};

/// Moves depth discontinuities onto nearby colour edges (docs/design.md section 3, step 2b).
///
/// A discontinuity is a pair of valid pixels on one row (or column) whose depths differ by an
/// occluding jump (isOccludingJump(), the edge-alignment measure's 5 cm + 3 %), with at most
/// `maxGap` invalid pixels between them. Along that line, the strongest grey-level edge within
/// `radius` pixels of the discontinuity (the edge's normal within 45 degrees of the line, at
/// least `minGradient` strong, not crossing another discontinuity) becomes the new boundary:
/// pixels between the old and the new boundary take the depth of the last pixel on their new
/// side, so every refined pixel holds the foreground's or the background's depth, never a mix.
/// Rows are refined first, then columns (the first and last row and column, which lack a
/// neighbouring line, are not refined along themselves). Pixels not within `radius` of a
/// discontinuity with a colour edge are left untouched, bit for bit.
///
/// `depth`: CV_32FC1 metres, 0 invalid; `label`: CV_8UC1 DepthLabel of the same size, changed
/// pixels get kDepthFilled; `colorRgb`: CV_8UC3 RGB of the same size. Returns the number of
/// pixels whose depth changed. Throws PreconditionError on other types or sizes or invalid options.
int refineDepthEdges(cv::Mat& depth, cv::Mat& label, const cv::Mat& colorRgb,
                     const EdgeRefinementOptions& options = {});

}  // namespace geomr
