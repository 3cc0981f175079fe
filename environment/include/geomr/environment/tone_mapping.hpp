#pragma once
// The camera's tone curve and its inverse (docs/design.md section 7, "HDR"): LDR camera images
// become linear HDR radiance before they light anything, and HDR panoramas become pictures.
//
// Curve (display value c in [0, 1] before sRGB encoding, radiance L >= 0, exposure e, white W):
//   toDisplay   c = T(x) = x (1 + 1/W) / (1 + x),  x = min(e L, W)   (Reinhard 2002 with T(W) = 1)
//   toRadiance  L = T^-1(c) / e = c / (1 + 1/W - c) / e
// then c is sRGB encoded (IEC 61966-2-1) into 8 bits. The slope at 0 is 1 + 1/W (about 1), so
// dark and mid tones stay nearly linear, while a saturated pixel (c = 1) expands to radiance W / e
// (default 8): the highlights a camera clips come back brighter than the diffuse white around them.
// (The renderer's display curve, a linear segment with an exponential shoulder, is another one:
// toneMap in lighting/tone_mapping.hpp.)

#include <opencv2/core/mat.hpp>

#include "geomr/core/colour.hpp"  // srgbToLinear, linearToSrgb

namespace geomr {

/// Reinhard's global operator scaled so that radiance white / exposure maps to display white.
struct ReinhardCurve {
  float exposure = 1.0f;  ///< e: radiance scale before the curve (camera exposure), > 0
  float white = 8.0f;     ///< W: scaled radiance that maps to display white, > 0
  /// Throws PreconditionError unless exposure and white are finite and > 0.
  void validate() const;

  /// Display value c in [0, 1] (linear, before sRGB encoding) of radiance L.
  float toDisplay(float radiance) const;
  /// Radiance of display value c in [0, 1].
  float toRadiance(float display) const;
};

/// Camera image (CV_8UC3 RGB, sRGB encoded) to linear HDR radiance (CV_32FC3 RGB): sRGB decoding,
/// then ReinhardCurve::toRadiance (a 256-entry table per call).
cv::Mat srgb8ToRadiance(const cv::Mat& rgb8, const ReinhardCurve& curve = {});
/// Linear radiance (CV_32FC3 RGB, or any other CV_32F channel count) to a picture:
/// ReinhardCurve::toDisplay, sRGB encoding; CV_8U of the same channel count, rounded.
cv::Mat radianceToSrgb8(const cv::Mat& linear, const ReinhardCurve& curve = {});
/// As radianceToSrgb8, as floats in [0, 1] (sRGB encoded, not rounded): what evaluations compare.
cv::Mat radianceToSrgbFloat(const cv::Mat& linear, const ReinhardCurve& curve = {});

}  // namespace geomr
