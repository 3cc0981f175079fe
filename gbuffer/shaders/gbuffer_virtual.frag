#version 450 core
#include "common.glsl"
#include "real_surface.glsl"

in vec3 vPosition;
in vec3 vNormal;
in vec2 vUv;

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

// Geometric specular antialiasing (Kaplanyan et al. 2016, Tokuyoshi and Kaplanyan 2019, as
// Filament's normal filtering): widens the lobe by the variance of the normal over the pixel
// footprint, so a glossy or mirror surface whose normal turns fast (silhouettes, small radii)
// returns the average of what the pixel sees instead of one aliased sample of it.
const float kNormalVariance = 0.15;  // screen-space variance of the pixel filter, pixels^2
const float kMaxKernelRoughness = 0.2;  // clamp of the added alpha^2
float filteredRoughness(float perceptualRoughness, vec3 n) {
  vec3 du = dFdx(n), dv = dFdy(n);
  float kernel = min(2.0 * kNormalVariance * (dot(du, du) + dot(dv, dv)), kMaxKernelRoughness);
  float alpha = perceptualRoughness * perceptualRoughness;
  return sqrt(sqrt(clamp(alpha * alpha + kernel, 0.0, 1.0)));  // perceptual = alpha^(1/2)
}

// Share of the pixel the surface covers at a smooth silhouette, where n.v falls to 0: (n.v)^2
// falls linearly with the distance to the contour, so (n.v)^2 over its screen gradient is that
// distance in pixels, and a box-filtered straight edge covers 0.5 + distance. 1 away from
// contours (and on faces seen flat or edge-on, where the gradient vanishes).
float silhouetteCoverage(float NoV) {
  float q = NoV * NoV;
  float gradient = length(vec2(dFdx(q), dFdy(q)));
  return clamp(0.5 + q / max(gradient, 1e-6), 0.0, 1.0);
}

void main() {
  vec3 n = normalize(vNormal);
  // Two-sided: the normal faces the camera (the view vector is -position).
  if (dot(n, vPosition) > 0.0) n = -n;
  // Derivatives first: they are undefined after a discard in the 2 x 2 quad.
  float roughness = filteredRoughness(uRoughness, n);
  float silhouette = silhouetteCoverage(max(dot(n, normalize(-vPosition)), 0.0));
  float zReal = realDepthMedian(ivec2(gl_FragCoord.xy));
  float z = vPosition.z;
  // Occlusion by real geometry, softened as ARCore's depth API does: saturate((real - virtual) / 1 cm).
  float coverage = zReal > 0.0 ? clamp((zReal - z) / uSoftEdge, 0.0, 1.0) : 1.0;
  coverage *= silhouette;
  if (coverage <= 0.0) discard;
  vec3 base = uBaseColor;
  if (uHasBaseColorMap != 0) base *= texture(uBaseColorMap, vUv * uUvTransform.xy + uUvTransform.zw).rgb;
  vec3 albedo = base * (1.0 - uMetalness);
  vec3 f0 = vec3(0.16 * uReflectance * uReflectance * (1.0 - uMetalness)) + base * uMetalness;
  gb1 = vec4(packNormal24(n), roughness);
  gb2 = vec4(albedo, float(uMaterialId) / 255.0);
  gb3 = vec4(f0, 1.0);
  gbDepth = z;
  gbCoverage = coverage;
}
