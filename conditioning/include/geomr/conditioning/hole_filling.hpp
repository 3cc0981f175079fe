#pragma once

#include <opencv2/core/mat.hpp>

namespace geomr {

/// Options of fillDepthHoles().
struct HoleFillingOptions {
  /// Connected holes (4-connected invalid pixels inside the field of view) of more pixels than
  /// this stay invalid: large holes are missing surfaces, not sensor dropouts.
  int maxHoleArea = 600;
  /// Window radius in pixels from which a hole pixel takes its depth.
  int radius = 3;
  /// Colour similarity scale (RGB distance in 0-255 units) of the joint-bilateral weights.
  float colorSigma = 12.0f;
  /// Two depths belong to different surfaces when they differ by more than
  /// `jumpBase + jumpPerMetre * z` metres (the PEAC discontinuity threshold, docs/design.md section
  /// 4).
  float jumpBase = 0.02f;
  float jumpPerMetre = 0.04f;

  void validate() const;  ///< throws PreconditionError for non-positive sizes or scales
};

/// Fills small holes in depth (docs/design.md section 3 step 3), edge-aware and guided by colour.
///
/// Hole pixels are visited from the hole border inwards (by distance to the nearest valid pixel),
/// so each takes its depth from measured pixels or pixels filled before it. The candidates in the
/// window are split into depth layers at discontinuities (no layer holds a gap between depths
/// larger than the jump threshold); the layer with the largest joint-bilateral weight (colour
/// similarity x spatial distance) wins, and the pixel gets that layer's depth from a weighted
/// least-squares fit of inverse depth, affine in pixel coordinates (exact on planes), clamped to
/// the layer's range. A filled value therefore never mixes depths across a discontinuity.
///
/// `depth`: CV_32FC1 metres, 0 invalid; `label`: CV_8UC1 DepthLabel (pixels labelled
/// kDepthOutside are never filled); `colorRgb`: CV_8UC3 of the same size (empty: depth-only
/// weights). Filled pixels get label kDepthFilled. Returns the number of pixels filled. Throws
/// PreconditionError for images of other types or sizes and for invalid options.
int fillDepthHoles(cv::Mat& depth, cv::Mat& label, const cv::Mat& colorRgb,
                   const HoleFillingOptions& options = {});

}  // namespace geomr
