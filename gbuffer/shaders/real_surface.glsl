// Real surfaces of the differential G-Buffer, read from the conditioned frame (docs/design.md section 6).
// Used by the G-Buffer fill and by the lighting pass, which needs the real surface under a
// partially covering virtual edge.

uniform sampler2D uRealDepth;    // R32F, metres along the optical axis, 0 = invalid
uniform sampler2D uRealNormal;   // RGB32F, unit normal, camera frame (after manipulation)
uniform sampler2D uCameraColor;  // SRGB8_ALPHA8: texel fetches return display-linear colour
uniform usampler2D uRegions;     // R8UI, region index (0 = default material)

#define MAX_REGIONS 64
// Per region: base colour (rgb) and perceptual roughness (a); reflectance, metalness, relight
// flag (1: full PBR with the camera albedo, 0: shadow only, Algorithm 4.8), unused.
uniform vec4 uRegionColorRoughness[MAX_REGIONS];
uniform vec4 uRegionParams[MAX_REGIONS];

struct Surface {
  vec3 position;  // camera frame, metres
  vec3 normal;    // camera frame, unit
  float roughness;
  vec3 albedo;    // diffuse albedo A = C (1 - M)
  vec3 f0;        // 0.16 R^2 (1 - M) + C M
  float ao;
  uint id;
};

// f0 and albedo of docs/design.md section 6 (thesis Eq. 3.1, 3.2).
void applyMaterial(vec3 baseColor, float reflectance, float metalness, inout Surface s) {
  s.albedo = baseColor * (1.0 - metalness);
  s.f0 = vec3(0.16 * reflectance * reflectance * (1.0 - metalness)) + baseColor * metalness;
}

bool realSurface(ivec2 px, out Surface s) {
  float z = texelFetch(uRealDepth, px, 0).r;
  s.id = 0u;
  if (!(z > 0.0)) return false;
  uint region = min(texelFetch(uRegions, px, 0).r, uint(MAX_REGIONS - 1));
  vec4 cr = uRegionColorRoughness[region];
  vec4 p = uRegionParams[region];
  s.position = backproject(vec2(px), z);
  s.normal = normalize(texelFetch(uRealNormal, px, 0).xyz);
  s.roughness = cr.a;
  vec3 camera = texelFetch(uCameraColor, px, 0).rgb;
  applyMaterial(camera * cr.rgb, p.x, p.y, s);
  s.ao = 1.0;
  s.id = 1u + region;
  return true;
}

// The 3 x 3 median of the real depth around px (invalid pixels count as infinitely far; 0 when
// at least 5 of the 9 are invalid): the depth the occlusion test and the shadows of real
// receivers use, so that single-pixel depth islands next to a silhouette (depth that disagrees
// with the colour edge) neither punch holes into a virtual object nor take a virtual shadow.
// Sorting network of McGuire, "A fast, small-radius GPU median filter" (ShaderX6, 2008).
#define GEOMR_S2(a, b) { float t = a; a = min(t, b); b = max(t, b); }
#define GEOMR_MN3(a, b, c) GEOMR_S2(a, b); GEOMR_S2(a, c);
#define GEOMR_MX3(a, b, c) GEOMR_S2(b, c); GEOMR_S2(a, c);
#define GEOMR_MNMX3(a, b, c) GEOMR_MX3(a, b, c); GEOMR_S2(a, b);
#define GEOMR_MNMX4(a, b, c, d) GEOMR_S2(a, b); GEOMR_S2(c, d); GEOMR_S2(a, c); GEOMR_S2(b, d);
#define GEOMR_MNMX5(a, b, c, d, e) GEOMR_S2(a, b); GEOMR_S2(c, d); GEOMR_MN3(a, c, e); GEOMR_MX3(b, d, e);
#define GEOMR_MNMX6(a, b, c, d, e, f) GEOMR_S2(a, d); GEOMR_S2(b, e); GEOMR_S2(c, f); GEOMR_MN3(a, b, c); GEOMR_MX3(d, e, f);
float realDepthMedian(ivec2 px) {
  const float kFar = 1e30;
  ivec2 last = textureSize(uRealDepth, 0) - 1;
  float v[9];
  for (int i = 0; i < 9; ++i) {
    ivec2 q = clamp(px + ivec2(i % 3 - 1, i / 3 - 1), ivec2(0), last);
    float z = texelFetch(uRealDepth, q, 0).r;
    v[i] = z > 0.0 ? z : kFar;
  }
  GEOMR_MNMX6(v[0], v[1], v[2], v[3], v[4], v[5]);
  GEOMR_MNMX5(v[1], v[2], v[3], v[4], v[6]);
  GEOMR_MNMX4(v[2], v[3], v[4], v[7]);
  GEOMR_MNMX3(v[3], v[4], v[8]);
  return v[4] < kFar ? v[4] : 0.0;
}
