#version 450 core
// Screen-space reflections (screen_space_reflections.hpp; docs/design.md section 7): the mirror
// ray of each G-Buffer pixel is marched in screen space with perspective-correct depth (McGuire
// and Mara, "Efficient GPU Screen-Space Ray Tracing", JCGT 2014) over a hierarchical minimum-
// depth buffer (Uludag, "Hi-Z Screen-Space Cone-Traced Reflections", GPU Pro 5): a step of
// 2^level pixels is taken whole where the ray stays in front of the minimum depth of the cells
// at both ends, the level grows after such a step and shrinks where it cannot be taken, and at
// level 0 a step whose depth interval overlaps a surface's [depth, depth + thickness] hits it (refined by
// bisection). The hit's lit colour (mips blurred by roughness) replaces the probe's specular
// radiance, weighted by the lighting pass's IBL factor and a confidence.
#include "common.glsl"

uniform sampler2D uColor;  // the lit frame (RGBA16F), mips
uniform float uColorLods;
uniform sampler2D uHiZ;    // R32F minimum depth, metres, mips
uniform int uHiZLevels;
uniform sampler2D uGb1, uGb2, uGbDepth;
uniform sampler2D uReflectionWeight, uReflectionFallback;
uniform int uMaxSteps;
uniform float uThickness;    // metres a surface is assumed to extend behind its depth
uniform float uMaxDistance;  // metres along the ray
uniform float uMaxRoughness;

layout(location = 0) out vec4 outDelta;

vec2 project(vec3 p) { return uIntrinsics.xy * p.xy / p.z + uIntrinsics.zw; }

// Minimum depth at image point s (pixel centres at integers) on `level`.
float minDepth(vec2 s, int level) {
  ivec2 size = max(textureSize(uHiZ, 0) >> level, ivec2(1));
  ivec2 c = clamp(ivec2(floor(s + 0.5)) >> level, ivec2(0), size - 1);
  return texelFetch(uHiZ, c, level).r;
}

// Marches from p0 along unit r; true with the image point of the hit and its share t of the
// marched segment.
bool trace(vec3 p0, vec3 r, out vec2 hit, out float tHit) {
  float len = uMaxDistance;
  const float kNear = 0.05;
  if (p0.z + r.z * len < kNear) len = (kNear - p0.z) / r.z;
  vec3 p1 = p0 + r * len;
  vec2 s0 = project(p0), s1 = project(p1);
  float h0 = 1.0 / p0.z, h1 = 1.0 / p1.z;
  vec2 d = s1 - s0;
  float pixels = max(abs(d.x), abs(d.y));
  if (pixels < 1.0) return false;
  // Leave at the image border.
  vec2 size = vec2(textureSize(uHiZ, 0));
  vec2 lo = (vec2(-0.5) - s0) / d, hi = (size - 0.5 - s0) / d;
  vec2 exitT = max(lo, hi);  // per axis, where the ray leaves the image (d != 0)
  float tEnd = 1.0;
  if (abs(d.x) > 1e-6) tEnd = min(tEnd, exitT.x);
  if (abs(d.y) > 1e-6) tEnd = min(tEnd, exitT.y);
  float dt = 1.0 / pixels;
  float t = 1.5 * dt;  // off the pixel itself
  int level = 0;
  for (int i = 0; i < uMaxSteps && t < tEnd; ++i) {
    float tb = min(t + dt * float(1 << level), tEnd);
    float za = 1.0 / mix(h0, h1, t), zb = 1.0 / mix(h0, h1, tb);
    vec2 sa = s0 + d * t, sb = s0 + d * tb;
    if (max(za, zb) < min(minDepth(sa, level), minDepth(sb, level))) {
      t = tb;  // in front of everything under the step
      level = min(level + 1, uHiZLevels - 1);
      continue;
    }
    if (level > 0) {
      --level;
      continue;
    }
    // The step's depth interval overlaps the surface [scene, scene + thickness] (McGuire and
    // Mara): steep rays cross more than the thickness within one pixel.
    float scene = minDepth(sb, 0);
    if (max(za, zb) >= scene && min(za, zb) <= scene + uThickness) {
      float a = t, b = tb;
      for (int k = 0; k < 5; ++k) {  // the first point behind the surface
        float m = 0.5 * (a + b);
        float zm = 1.0 / mix(h0, h1, m);
        if (zm >= minDepth(s0 + d * m, 0)) b = m; else a = m;
      }
      hit = s0 + d * b;
      tHit = b;
      return scene < 1e29;
    }
    t = tb;
  }
  return false;
}

void main() {
  ivec2 px = ivec2(gl_FragCoord.xy);
  outDelta = vec4(0.0);
  vec3 weight = texelFetch(uReflectionWeight, px, 0).rgb;
  if (all(lessThanEqual(weight, vec3(0.0)))) return;
  vec4 a = texelFetch(uGb1, px, 0);
  float roughness = a.a;
  float z = texelFetch(uGbDepth, px, 0).r;
  if (!(z > 0.0) || roughness >= uMaxRoughness) return;
  vec3 p = backproject(vec2(px), z);
  vec3 n = unpackNormal24(a.rgb);
  vec3 v = normalize(-p);
  vec3 r = reflect(-v, n);
  vec2 hit;
  float tHit;
  if (!trace(p + n * (0.002 * z), r, hit, tHit)) return;
  ivec2 hp = ivec2(floor(hit + 0.5));
  vec3 hitNormal = unpackNormal24(texelFetch(uGb1, hp, 0).rgb);
  if (dot(hitNormal, r) > 0.0) return;  // the back of a surface: the ray went behind it
  vec2 size = vec2(textureSize(uColor, 0));
  vec2 border = min(hit + 0.5, size - 0.5 - hit);
  float confidence = clamp(min(border.x, border.y) / (0.05 * size.y), 0.0, 1.0) *
                     (1.0 - smoothstep(0.75 * uMaxRoughness, uMaxRoughness, roughness)) *
                     (1.0 - smoothstep(0.8, 1.0, tHit)) * smoothstep(-0.9, -0.5, r.z);
  // The cone of the GGX lobe (alpha = roughness^2) widens with the distance to the hit, pixels.
  float spread = roughness * roughness * length(hit - vec2(px));
  vec3 radiance = textureLod(uColor, (hit + 0.5) / size, clamp(log2(1.0 + spread), 0.0, uColorLods)).rgb;
  vec3 fallback = texelFetch(uReflectionFallback, px, 0).rgb;
  outDelta = vec4(confidence * (weight * radiance - fallback), 0.0);
}
