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
