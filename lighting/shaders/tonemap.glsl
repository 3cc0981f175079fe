// Tone mapping and its inverse (mirrored by lighting/src/tone_mapping.cpp).
// T(x) = x up to the knee k, then k + (1 - k)(1 - exp(-(x - k) / (1 - k))): C1, strictly
// increasing, invertible on [0, 1), so the camera image survives the HDR round trip.
uniform float uKnee;

vec3 toneMap(vec3 x) {
  vec3 s = vec3(1.0 - uKnee);
  vec3 hi = uKnee + s * (1.0 - exp(-(x - uKnee) / s));
  return mix(x, hi, step(uKnee, x));
}
vec3 inverseToneMap(vec3 y) {
  y = min(y, vec3(1.0 - 0.5 / 255.0));
  vec3 s = vec3(1.0 - uKnee);
  vec3 hi = uKnee - s * log(1.0 - (y - uKnee) / s);
  return mix(y, hi, step(uKnee, y));
}
vec3 linearToSrgb(vec3 c) {
  c = clamp(c, 0.0, 1.0);
  return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}
