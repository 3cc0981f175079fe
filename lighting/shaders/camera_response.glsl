// The camera response and its inverse (lighting/camera_response.hpp, mirrored by
// lighting/src/camera_response.cpp): display value c in [0, 1], linear before sRGB encoding;
// radiance L; x = uCameraExposure L.
uniform int uResponse;           // 0 srgb, 1 srgb+knee, 2 reinhard
uniform float uCameraExposure;   // e > 0
uniform float uResponseWhite;    // W of reinhard
uniform float uResponseKnee;     // k of srgb+knee, in (0, 1)

vec3 responseToDisplay(vec3 radiance) {
  vec3 x = max(radiance * uCameraExposure, vec3(0.0));
  if (uResponse == 0) return min(x, vec3(1.0));
  if (uResponse == 1) {
    float k = uResponseKnee, s = 1.0 - k;
    return mix(x, k + s * (1.0 - exp(-(x - k) / s)), step(k, x));
  }
  vec3 xc = min(x, vec3(uResponseWhite));
  return xc * (1.0 + 1.0 / uResponseWhite) / (1.0 + xc);
}
vec3 responseToRadiance(vec3 display) {
  vec3 c = clamp(display, 0.0, 1.0);
  if (uResponse == 0) return c / uCameraExposure;
  if (uResponse == 1) {
    float k = uResponseKnee, s = 1.0 - k;
    vec3 y = min(c, vec3(1.0 - 0.5 / 255.0));
    return mix(y, k - s * log(1.0 - (y - k) / s), step(k, y)) / uCameraExposure;
  }
  return c / (1.0 + 1.0 / uResponseWhite - c) / uCameraExposure;
}
vec3 linearToSrgb(vec3 c) {
  c = clamp(c, 0.0, 1.0);
  return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}
