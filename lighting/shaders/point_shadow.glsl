// Point-light shadow lookup (point_shadows.hpp): cube `cube` of uPointShadowMaps stores the
// distance from the light to the nearest caster over the light's range.
uniform samplerCubeArrayShadow uPointShadowMaps;
uniform float uPointShadowTexel;  // 2 / face size: one texel at a face's centre, direction units

// Share of the light reaching the point `fromLight` (metres, from the light, camera frame; the
// receiver after its normal offset) past the casters of cube `cube`: PCF over (2 r + 1)^2
// bilinear taps one texel apart in the plane perpendicular to the direction (r = 0: one tap).
// Seamless cube filtering lets taps near a face edge read the neighbouring face.
float pointShadowLookup(int cube, vec3 fromLight, float range, int pcfRadius) {
  float d = length(fromLight);
  if (d >= range) return 1.0;  // outside the light's range: no light to shadow
  vec3 dir = fromLight / d;
  vec3 a = abs(dir.y) < 0.9 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
  vec3 t = normalize(cross(a, dir)), b = cross(dir, t);
  // 0.2 % of the distance: float precision and the caster mesh's rasterisation.
  float reference = d * (1.0 - 0.002) / range;
  float sum = 0.0, count = 0.0;
  for (int y = -pcfRadius; y <= pcfRadius; ++y) {
    for (int x = -pcfRadius; x <= pcfRadius; ++x) {
      vec3 tap = dir + (float(x) * t + float(y) * b) * uPointShadowTexel;
      sum += texture(uPointShadowMaps, vec4(tap, float(cube)), reference);
      count += 1.0;
    }
  }
  return sum / count;
}
