#pragma once
// Tone mapping of the HDR accumulation buffer and its inverse for the camera image (docs/design.md
// section 7). CPU mirror of lighting/shaders/tonemap.glsl.

#include <opencv2/core/matx.hpp>

#include "geomr/core/colour.hpp"  // srgbToLinear, linearToSrgb

namespace geomr {

/// T(x) = x for x <= knee, else knee + (1 - knee)(1 - exp(-(x - knee) / (1 - knee))): linear
/// through the mid-tones (camera colours keep their values), a C1 shoulder above the knee, and
/// invertible on [0, 1) so that the camera image survives the HDR round trip unchanged.
float toneMap(float x, float knee);
/// Inverse of toneMap for display-linear y in [0, 1]; y is clamped to 1 - 0.5 / 255 so white
/// maps to a finite radiance.
float inverseToneMap(float y, float knee);
/// Display-linear HDR radiance of an sRGB camera pixel (8 bits per channel, channel 0 red) as
/// the renderer and the light estimation see it: sRGB decoding, inverseToneMap, / exposure.
cv::Vec3f cameraPixelRadiance(const cv::Vec3b& srgb, float knee, float exposure);

}  // namespace geomr
