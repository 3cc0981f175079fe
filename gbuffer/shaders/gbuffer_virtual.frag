#version 450 core
#include "common.glsl"

in vec3 vPosition;
in vec3 vNormal;
in vec2 vUv;

uniform sampler2D uRealDepth;  // R32F metres, 0 = invalid (no real surface: nothing occludes)
uniform vec3 uBaseColor;
uniform float uRoughness;
uniform float uReflectance;
uniform float uMetalness;
uniform uint uMaterialId;
uniform float uSoftEdge;  // metres of depth difference over which occlusion fades (0.01)
uniform int uHasBaseColorMap;
uniform sampler2D uBaseColorMap;  // sRGB texture, linear on fetch
uniform vec4 uUvTransform;  // tiling (xy), offset (zw)

layout(location = 0) out vec4 gb1;
layout(location = 1) out vec4 gb2;
layout(location = 2) out vec4 gb3;
layout(location = 3) out float gbDepth;
layout(location = 4) out float gbCoverage;

void main() {
  float zReal = texelFetch(uRealDepth, ivec2(gl_FragCoord.xy), 0).r;
  float z = vPosition.z;
  // Occlusion by real geometry, softened as ARCore's depth API does: saturate((real - virtual) / 1 cm).
  float coverage = zReal > 0.0 ? clamp((zReal - z) / uSoftEdge, 0.0, 1.0) : 1.0;
  if (coverage <= 0.0) discard;
  vec3 n = normalize(vNormal);
  // Two-sided: the normal faces the camera (the view vector is -position).
  if (dot(n, vPosition) > 0.0) n = -n;
  vec3 base = uBaseColor;
  if (uHasBaseColorMap != 0) base *= texture(uBaseColorMap, vUv * uUvTransform.xy + uUvTransform.zw).rgb;
  vec3 albedo = base * (1.0 - uMetalness);
  vec3 f0 = vec3(0.16 * uReflectance * uReflectance * (1.0 - uMetalness)) + base * uMetalness;
  gb1 = vec4(packNormal24(n), uRoughness);
  gb2 = vec4(albedo, float(uMaterialId) / 255.0);
  gb3 = vec4(f0, 1.0);
  gbDepth = z;
  gbCoverage = coverage;
}
