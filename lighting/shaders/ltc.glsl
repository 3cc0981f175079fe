// Rectangular area lights by linearly transformed cosines (Heitz, Dupuy, Hill and Neubelt 2016;
// docs/design.md section 7). CPU mirror: lighting/src/ltc.cpp (geomr/lighting/ltc.hpp), which
// documents the table. Include after brdf.glsl (PI, envBrdfApprox).

// The fitted GGX table (tools/ltc_fit), x: sqrt(1 - n.v), y: perceptual roughness, nodes at texel
// centres. Layer 0: (m00, m02, m20, m22) of M^-1 = [[m00, 0, m02], [0, 1, 0], [m20, 0, m22]];
// layer 1: (norm, fresnel).
uniform sampler2DArray uLtc;

vec2 ltcUv(float perceptualRoughness, float NoV) {
  float size = float(textureSize(uLtc, 0).x);
  vec2 t = vec2(sqrt(1.0 - clamp(NoV, 0.0, 1.0)), clamp(perceptualRoughness, 0.0, 1.0));
  return (t * (size - 1.0) + 0.5) / size;
}

// Edge term of Lambert's polygon formula for unit a, b: angle(a, b) z . (a x b) / |a x b|, the
// angle from atan so nearly parallel edges stay accurate.
float ltcEdge(vec3 a, vec3 b) {
  vec3 c = cross(a, b);
  float s = length(c);
  return (s > 1e-7 ? atan(s, dot(a, b)) / s : 1.0) * c.z;
}

// int_P max(z, 0) / pi dw of the quad q (directions from the shading point, any length), two-sided:
// clipped to z >= 0 (Sutherland-Hodgman; a quad gives at most 5 corners), then the edge sum.
float ltcPolygon(vec3 q[4]) {
  vec3 p[5];
  int n = 0;
  for (int i = 0; i < 4; ++i) {
    vec3 a = q[i], b = q[(i + 1) % 4];
    if (a.z >= 0.0) p[n++] = a;
    if ((a.z >= 0.0) != (b.z >= 0.0)) p[n++] = mix(a, b, a.z / (a.z - b.z));
  }
  if (n < 3) return 0.0;
  float sum = 0.0;
  for (int i = 0; i < n; ++i) sum += ltcEdge(normalize(p[i]), normalize(p[(i + 1) % n]));
  return abs(sum) / (2.0 * PI);
}

// The corners of the rectangle (centre c, half extents hu, hv, emitting along e) relative to p in
// the shading frame of normal n and view v (z = n, x = v on the tangent plane); false where p
// lies behind the emitting side.
bool ltcCorners(vec3 c, vec3 hu, vec3 hv, vec3 e, vec3 p, vec3 n, vec3 v, out vec3 q[4]) {
  if (dot(p - c, e) <= 0.0) return false;
  vec3 x = v - n * dot(n, v);
  if (dot(x, x) < 1e-12) {  // normal view: the lobe is isotropic, any tangent will do
    x = cross(n, abs(n.z) < 0.9 ? vec3(0.0, 0.0, 1.0) : vec3(1.0, 0.0, 0.0));
  }
  x = normalize(x);
  mat3 toShading = transpose(mat3(x, cross(n, x), n));
  vec3 d = c - p;
  q[0] = toShading * (d - hu - hv);
  q[1] = toShading * (d + hu - hv);
  q[2] = toShading * (d + hu + hv);
  q[3] = toShading * (d - hu + hv);
  return true;
}

// Outgoing radiance per unit emitted radiance: GGX specular by the fitted LTC (Fresnel split as
// f0 (norm - fresnel) + fresnel) plus Lambert diffuse weighted by 1 - E_spec as brdfCos (Burley
// diffuse is shaded as Lambert here).
vec3 ltcRectangle(vec3 c, vec3 hu, vec3 hv, vec3 e, vec3 p, vec3 n, vec3 v,
                  float perceptualRoughness, vec3 albedo, vec3 f0) {
  vec3 q[4];
  if (!ltcCorners(c, hu, hv, e, p, n, v, q)) return vec3(0.0);
  float NoV = max(dot(n, v), 1e-4);
  vec2 uv = ltcUv(perceptualRoughness, NoV);
  vec4 m = texture(uLtc, vec3(uv, 0.0));
  vec2 amplitude = texture(uLtc, vec3(uv, 1.0)).xy;
  mat3 inverseM = mat3(vec3(m.x, 0.0, m.z), vec3(0.0, 1.0, 0.0), vec3(m.y, 0.0, m.w));
  float diffuse = ltcPolygon(q);
  for (int k = 0; k < 4; ++k) q[k] = inverseM * q[k];
  vec3 specular = ltcPolygon(q) * (f0 * (amplitude.x - amplitude.y) + amplitude.y);
  vec2 ab = envBrdfApprox(NoV, perceptualRoughness);
  vec3 weight = clamp(1.0 - (f0 * ab.x + ab.y), 0.0, 1.0);
  return specular + albedo * weight * diffuse;
}

// Irradiance over pi per unit emitted radiance (a white Lambertian's radiance; exact).
float ltcRectangleLambert(vec3 c, vec3 hu, vec3 hv, vec3 e, vec3 p, vec3 n) {
  vec3 q[4];
  return ltcCorners(c, hu, hv, e, p, n, n, q) ? ltcPolygon(q) : 0.0;
}
