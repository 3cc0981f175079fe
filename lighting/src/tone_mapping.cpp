#include "geomr/lighting/tone_mapping.hpp"

#include <algorithm>
#include <cmath>

namespace geomr {

float toneMap(float x, float knee) {
  if (x <= knee) return x;
  const float s = 1.0f - knee;
  return knee + s * (1.0f - std::exp(-(x - knee) / s));
}

float inverseToneMap(float y, float knee) {
  y = std::min(y, 1.0f - 0.5f / 255.0f);
  if (y <= knee) return y;
  const float s = 1.0f - knee;
  return knee - s * std::log(1.0f - (y - knee) / s);
}

cv::Vec3f cameraPixelRadiance(const cv::Vec3b& srgb, float knee, float exposure) {
  cv::Vec3f radiance;
  for (int ch = 0; ch < 3; ++ch) {
    radiance[ch] = inverseToneMap(srgbToLinear(srgb[ch] / 255.0f), knee) / exposure;
  }
  return radiance;
}

}  // namespace geomr
