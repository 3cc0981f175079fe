#pragma once
// The camera response: how the camera turned scene radiance into the 8-bit sRGB pixels GeoMR
// receives, and its inverse (docs/design.md section 7, "Camera response"). One curve for the whole
// pipeline: the renderer linearises the camera image with it and applies its forward to the HDR
// composite, so that an untouched real pixel comes out as the camera's pixel; the light
// estimation and every environment method linearise the camera image with it; `geomr env-eval`
// synthesises its camera frames with it. GLSL mirror: lighting/shaders/camera_response.glsl.
//
// Display value c in [0, 1] is linear (before sRGB encoding, IEC 61966-2-1), radiance L >= 0 is
// in GeoMR's linear units, x = e L with the camera exposure e:
//   srgb       c = min(x, 1)                                   L = c / e
//   srgb+knee  c = x below the knee k, k + (1 - k)(1 - exp(-(x - k) / (1 - k))) above
//              (C1 shoulder; c is clamped to 1 - 0.5/255 before the inverse, so a saturated
//              pixel expands to a finite radiance, 2.73 / e for k = 0.6)
//   reinhard   c = x (1 + 1/W) / (1 + x), x clamped to [0, W]  L = c / (1 + 1/W - c) / e
//              (Reinhard 2002 scaled so that T(W) = 1: a saturated pixel expands to W / e)

#include <optional>
#include <string>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/matx.hpp>

#include "geomr/core/colour.hpp"  // srgbToLinear, linearToSrgb

namespace geomr {

struct CameraResponse {
  /// The values are camera_response.glsl's uResponse.
  enum class Curve {
    Srgb = 0,      ///< a standard camera: linear radiance x exposure, clipped at 1 (the default)
    SrgbKnee = 1,  ///< linear up to `knee`, highlight expansion above it (for clipped highlights)
    Reinhard = 2,  ///< Reinhard's global operator with white `white`
  };
  Curve curve = Curve::Srgb;
  float exposure = 1.0f;  ///< e: camera exposure, radiance scale before the curve, > 0
  float white = 8.0f;     ///< W of reinhard: scaled radiance that maps to display white, > 0
  float knee = 0.6f;      ///< k of srgb+knee, in (0, 1)

  /// Reinhard's curve with exposure e and white W: also the display curve of HDR panoramas.
  static CameraResponse reinhard(float exposure, float white = 8.0f) {
    return {Curve::Reinhard, exposure, white};
  }

  /// Throws PreconditionError unless exposure and white are finite and > 0 and 0 < knee < 1.
  void validate() const;
  /// Display value c in [0, 1] (linear, before sRGB encoding) of radiance L (negatives: 0).
  float toDisplay(float radiance) const;
  /// Radiance of display value c (clamped to [0, 1]); toDisplay(toRadiance(c)) = c.
  float toRadiance(float display) const;
  /// Radiance of one camera pixel (sRGB encoded, 8 bits per channel): sRGB decoding, toRadiance.
  cv::Vec3f pixelRadiance(const cv::Vec3b& srgb) const;
};

/// "srgb", "srgb+knee", "reinhard": the names of the command line and the scene file.
const char* toString(CameraResponse::Curve curve);
/// The curve of a name of toString; std::nullopt for any other text.
std::optional<CameraResponse::Curve> parseResponseCurve(const std::string& name);

/// Camera image (CV_8UC3 RGB, sRGB encoded) to linear HDR radiance (CV_32FC3 RGB): sRGB decoding,
/// then CameraResponse::toRadiance (a 256-entry table per call).
cv::Mat srgb8ToRadiance(const cv::Mat& rgb8, const CameraResponse& response = {});
/// Linear radiance (CV_32F, any channel count) to a picture: CameraResponse::toDisplay, sRGB
/// encoding; CV_8U of the same channel count, rounded. Non-finite values count as 0.
cv::Mat radianceToSrgb8(const cv::Mat& linear, const CameraResponse& response = {});
/// As radianceToSrgb8, as floats in [0, 1] (sRGB encoded, not rounded): what evaluations compare.
cv::Mat radianceToSrgbFloat(const cv::Mat& linear, const CameraResponse& response = {});

}  // namespace geomr
