#pragma once
// Colour arithmetic, defined once for every module: the sRGB transfer functions, Rec. 709
// luminance of linear radiance and Rec. 601 luma of display-encoded values (docs/design.md
// section 1).

#include <Eigen/Core>
#include <opencv2/core/types.hpp>

namespace geomr {

/// sRGB decoding (IEC 61966-2-1): display-encoded value in [0, 1] to linear.
float srgbToLinear(float c);
/// sRGB encoding: linear value (clamped to [0, 1]) to display-encoded.
float linearToSrgb(float c);

/// Rec. 709 luminance weights of linear RGB: the weights for radiance (lighting, environment).
inline constexpr float kLuminance709[3] = {0.2126f, 0.7152f, 0.0722f};
/// Rec. 601 luma weights of display-encoded RGB, as OpenCV's RGB2GRAY uses them: the weights
/// where matching OpenCV is the point (the guided filter's grey guide, FXAA).
inline constexpr float kLuma601[3] = {0.299f, 0.587f, 0.114f};

/// Rec. 709 luminance of linear RGB (channel 0 = red).
inline float luminance709(float r, float g, float b) {
  return kLuminance709[0] * r + kLuminance709[1] * g + kLuminance709[2] * b;
}
inline float luminance709(const Eigen::Vector3f& rgb) {
  return luminance709(rgb.x(), rgb.y(), rgb.z());
}
inline float luminance709(const cv::Vec3f& rgb) { return luminance709(rgb[0], rgb[1], rgb[2]); }
/// Rec. 709 luminance of a cv::Scalar holding linear RGB in channels 0..2 (e.g. cv::mean).
inline double luminance709(const cv::Scalar& rgb) {
  return kLuminance709[0] * rgb[0] + kLuminance709[1] * rgb[1] + kLuminance709[2] * rgb[2];
}

}  // namespace geomr
