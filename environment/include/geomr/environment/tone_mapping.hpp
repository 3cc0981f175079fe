#pragma once
// The camera's tone curve and its inverse (docs/design.md section 7, "HDR"): LDR camera images
// become linear HDR radiance before they light anything, and HDR panoramas become pictures.
//
// Curve (display value c in [0, 1] before sRGB encoding, radiance L >= 0, exposure e, white W):
//   forward  c = T(x) = x (1 + 1/W) / (1 + x),  x = min(e L, W)   (Reinhard 2002 with T(W) = 1)
//   inverse  L = T^-1(c) / e = c / (1 + 1/W - c) / e
// then c is sRGB encoded (IEC 61966-2-1) into 8 bits. The slope at 0 is 1 + 1/W (about 1), so
// dark and mid tones stay nearly linear, while a saturated pixel (c = 1) expands to radiance W / e
// (default 8): the highlights a camera clips come back brighter than the diffuse white around them.

#include <opencv2/core/mat.hpp>

#include "geomr/lighting/tone_mapping.hpp"  // srgbToLinear, linearToSrgb

namespace geomr {

struct ToneCurve {
  float exposure = 1.0f;  ///< e: radiance scale before the curve (camera exposure), > 0
  float white = 8.0f;     ///< W: scaled radiance that maps to display white, > 0
  /// Throws PreconditionError unless exposure and white are finite and > 0.
  void validate() const;

  /// Display value c in [0, 1] (linear, before sRGB encoding) of radiance L.
  float forward(float radiance) const;
  /// Radiance of display value c in [0, 1].
  float inverse(float display) const;
};

/// Camera image (CV_8UC3 RGB, sRGB encoded) to linear HDR radiance (CV_32FC3 RGB): sRGB decoding,
/// then ToneCurve::inverse (a 256-entry table per call).
cv::Mat inverseToneMap(const cv::Mat& rgb8, const ToneCurve& curve = {});
/// Linear radiance (CV_32FC3 RGB, or CV_32FC1) to a picture: ToneCurve::forward, sRGB encoding;
/// CV_8UC3 / CV_8UC1, rounded.
cv::Mat toneMap(const cv::Mat& linear, const ToneCurve& curve = {});
/// As toneMap, as floats in [0, 1] (sRGB encoded, not rounded): what evaluations compare.
cv::Mat toneMapFloat(const cv::Mat& linear, const ToneCurve& curve = {});

}  // namespace geomr
