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

float srgbToLinear(float c) {
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

float linearToSrgb(float c) {
  c = std::clamp(c, 0.0f, 1.0f);
  return c <= 0.0031308f ? c * 12.92f : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
}

}  // namespace geomr
