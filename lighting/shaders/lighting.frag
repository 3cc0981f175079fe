#version 450 core
// Deferred lighting of the differential G-Buffer into the HDR accumulation buffer (docs/design.md section 7).
#include "common.glsl"
#include "real_surface.glsl"
#include "brdf.glsl"
#include "ltc.glsl"
#include "camera_response.glsl"
#include "point_shadow.glsl"

uniform sampler2D uGb1, uGb2, uGb3, uGbDepth, uGbCoverage;
uniform sampler2D uRealNormalOriginal;  // normals before manipulation (differential reference)
// Ambient occlusion (ambient_occlusion.hpp): x of both worlds, y of the real geometry alone.
uniform sampler2D uAmbientOcclusion;
uniform sampler2DArrayShadow uShadowMaps;
uniform float uShadowMapTexel;  // 1 / shadow map size

#define MAX_LIGHTS 8
uniform int uLightCount;
uniform int uLightType[MAX_LIGHTS];  // 0 directional, 1 point, 2 spot, 3 rectangle (area)
uniform vec3 uLightAxisU[MAX_LIGHTS];  // area: half extents of the rectangle, camera frame, m
uniform vec3 uLightAxisV[MAX_LIGHTS];
uniform vec3 uLightColor[MAX_LIGHTS];  // colour x intensity (illuminance, or intensity / m^2)
uniform vec3 uLightDirection[MAX_LIGHTS];  // direction of travel, camera frame
uniform vec3 uLightPosition[MAX_LIGHTS];   // camera frame, metres
uniform float uLightRange[MAX_LIGHTS];     // metres (point, spot)
uniform vec2 uLightSpot[MAX_LIGHTS];       // scale, offset of the cone attenuation
uniform int uLightShadowLayer[MAX_LIGHTS];  // virtual casters layer or cube (+1: real), -1 none
uniform mat4 uLightShadowMatrix[MAX_LIGHTS];  // camera frame -> shadow map [0,1]^3 (after /w)
uniform float uLightShadowOffset[MAX_LIGHTS]; // normal offset, metres (per metre for spots)
uniform int uPcfRadius;
uniform float uShadowBias;  // window-depth bias of the compare

uniform int uEnvironment;  // 0 constant, 1 camera image, 2 prefiltered cube maps
uniform vec3 uAmbient;     // constant environment radiance (mode 0)
uniform float uEnvironmentIntensity;
uniform samplerCube uEnvSpecular;
uniform samplerCube uEnvIrradiance;
uniform sampler2D uDfg;
uniform int uHasDfg;
uniform float uEnvSpecularLods;  // mip count - 1 of uEnvSpecular
uniform mat3 uCameraToWorldRotation;
uniform float uCameraLods;  // mip count - 1 of the camera image
uniform float uExposure;

layout(location = 0) out vec4 outColor;   // HDR radiance (RGBA16F)
layout(location = 1) out float outShadow;  // shadow factor on real surfaces, 1 = unshadowed
// For the screen-space reflections (screen_space_reflections.hpp): the weight of reflected
// radiance in the IBL specular term, and that weight x the probe radiance it used.
layout(location = 2) out vec4 outReflectionWeight;
layout(location = 3) out vec4 outReflectionFallback;
// Set by environmentLight() for the last surface it shaded.
vec3 gReflectionWeight = vec3(0.0), gReflectionFallback = vec3(0.0);

// The camera image as HDR radiance: the inverse camera response, then undo the display exposure
// (tonemap.frag applies both forward again).
vec3 cameraRadiance(vec2 uv, float lod) {
  return responseToRadiance(textureLod(uCameraColor, uv, lod).rgb) / uExposure;
}

// The camera image as an environment (the single-image idea of thesis 3.2): the hemisphere
// behind the camera is the image mirrored through the image plane, d' = (x, y, |z|), so both
// halves meet without a seam at z = 0. The angle from the optical axis maps linearly to the
// distance from the image centre, reaching the border at 90 degrees. Directions the camera sees
// look up their own pixel (pinhole projection), blended into that mapping over the outer 15 % of
// the image: a mirror's silhouette, which reflects along the view ray, shows what lies behind it.
vec3 cameraEnvironment(vec3 r, float lod) {
  vec3 d = vec3(r.xy, abs(r.z));
  float theta = acos(clamp(d.z, -1.0, 1.0));
  vec2 dir = length(d.xy) > 1e-6 ? normalize(d.xy) : vec2(0.0);
  vec2 uv = 0.5 + 0.5 * dir * (theta / (0.5 * PI));
  if (r.z > 1e-3) {
    vec2 seen = (uIntrinsics.xy * r.xy / r.z + uIntrinsics.zw + 0.5) /
                vec2(textureSize(uCameraColor, 0));
    float border = min(min(seen.x, 1.0 - seen.x), min(seen.y, 1.0 - seen.y));
    uv = mix(uv, seen, smoothstep(0.0, 0.15, border));
  }
  return cameraRadiance(clamp(uv, 0.0, 1.0), lod);
}

// Diffuse ambient radiance around camera-frame normal n (the environment's irradiance over pi).
vec3 ambientRadiance(vec3 n) {
  if (uEnvironment == 1) return cameraRadiance(vec2(0.5), uCameraLods) * uEnvironmentIntensity;
  if (uEnvironment == 2) {
    return texture(uEnvIrradiance, uCameraToWorldRotation * n).rgb * uEnvironmentIntensity;
  }
  return uAmbient * uEnvironmentIntensity;
}

// Image-based lighting: diffuse and split-sum specular.
vec3 environmentLight(Surface s, vec3 v) {
  vec3 n = s.normal;
  float NoV = max(dot(n, v), 1e-4);
  vec3 r = reflect(-v, n);
  vec2 dfg = uHasDfg != 0 ? texture(uDfg, vec2(NoV, s.roughness)).rg
                          : envBrdfApprox(NoV, s.roughness);
  vec3 diffuse, specular;
  if (uEnvironment == 2) {
    diffuse = texture(uEnvIrradiance, uCameraToWorldRotation * n).rgb;
    specular = textureLod(uEnvSpecular, uCameraToWorldRotation * r,
                          s.roughness * uEnvSpecularLods).rgb;
  } else if (uEnvironment == 1) {
    diffuse = ambientRadiance(n) / uEnvironmentIntensity;
    specular = cameraEnvironment(r, s.roughness * uCameraLods);
  } else {
    diffuse = uAmbient;
    specular = uAmbient;
  }
  vec3 espec = s.f0 * dfg.x + dfg.y;
  gReflectionWeight = s.ao * espec;
  gReflectionFallback = gReflectionWeight * uEnvironmentIntensity * specular;
  return uEnvironmentIntensity * s.ao *
         (s.albedo * clamp(1.0 - espec, 0.0, 1.0) * diffuse + specular * espec);
}

// Illuminance at normal incidence from light i at p, and the unit direction to the light.
vec3 incident(int i, vec3 p, out vec3 l) {
  if (uLightType[i] == 0) {
    l = -uLightDirection[i];
    return uLightColor[i];
  }
  vec3 d = uLightPosition[i] - p;
  float d2 = max(dot(d, d), 1e-6);
  l = d * inversesqrt(d2);
  // Smooth window to zero at the range (Karis 2013, as Filament).
  float f = d2 / (uLightRange[i] * uLightRange[i]);
  float window = clamp(1.0 - f * f, 0.0, 1.0);
  vec3 e = uLightColor[i] * window * window / d2;
  if (uLightType[i] == 2) {
    float cone = clamp(dot(-l, uLightDirection[i]) * uLightSpot[i].x + uLightSpot[i].y, 0.0, 1.0);
    e *= cone * cone;
  }
  return e;
}

// Real casters are a coarse, noisy depth mesh: their receivers move further off the surface.
uniform float uRealCasterOffset;  // metres

float shadowLookup(int i, int layer, vec3 p, vec3 n, vec3 l, bool realReceiver) {
  float offset = uLightShadowOffset[i];
  bool realLayer = (layer - uLightShadowLayer[i]) == 1;
  if (uLightType[i] != 0) offset *= length(uLightPosition[i] - p);
  // Normal offset grows at grazing light (less acne), as in Holbert's normal offset shadows.
  offset *= 1.0 + 2.0 * (1.0 - clamp(dot(n, l), 0.0, 1.0));
  if (realLayer && realReceiver) offset = max(offset, uRealCasterOffset * p.z);
  vec3 q = p + n * offset;
  if (uLightType[i] == 1) {
    return pointShadowLookup(layer, q - uLightPosition[i], uLightRange[i], uPcfRadius);
  }
  vec4 s = uLightShadowMatrix[i] * vec4(q, 1.0);
  s.xyz /= s.w;
  if (any(lessThan(s.xyz, vec3(0.0))) || any(greaterThan(s.xyz, vec3(1.0)))) return 1.0;
  float sum = 0.0;
  float count = 0.0;
  for (int y = -uPcfRadius; y <= uPcfRadius; ++y) {
    for (int x = -uPcfRadius; x <= uPcfRadius; ++x) {
      vec2 uv = s.xy + vec2(x, y) * uShadowMapTexel;
      sum += texture(uShadowMaps, vec4(uv, float(layer), s.z - uShadowBias));
      count += 1.0;
    }
  }
  return sum / count;
}

// Visibility of light i from p through virtual and real casters.
float visibility(int i, vec3 p, vec3 n, vec3 l, bool realReceiver) {
  int layer = uLightShadowLayer[i];
  if (layer < 0) return 1.0;
  float v = shadowLookup(i, layer, p, n, l, realReceiver);
  v *= shadowLookup(i, layer + 1, p, n, l, realReceiver);
  return v;
}

// A rectangular area light of radiance L (uLightColor) emitting along uLightDirection from one
// side, by linearly transformed cosines (ltc.glsl; no shadows). With `brdf` the outgoing
// radiance of the surface (GGX specular by the fitted LTC, diffuse exact), else the irradiance E
// of a white Lambertian / pi (exact).
vec3 areaLight(int i, Surface s, vec3 v, vec3 n, bool brdf) {
  vec3 c = uLightPosition[i], hu = uLightAxisU[i], hv = uLightAxisV[i], e = uLightDirection[i];
  if (!brdf) return uLightColor[i] * ltcRectangleLambert(c, hu, hv, e, s.position, n);
  return uLightColor[i] *
         ltcRectangle(c, hu, hv, e, s.position, n, v, s.roughness, s.albedo, s.f0);
}

// Full PBR shading of a surface.
vec3 shade(Surface s, bool realReceiver) {
  vec3 v = normalize(-s.position);
  vec3 color = environmentLight(s, v);
  for (int i = 0; i < uLightCount; ++i) {
    if (uLightType[i] == 3) {
      color += areaLight(i, s, v, s.normal, true);
      continue;
    }
    vec3 l;
    vec3 e = incident(i, s.position, l);
    if (dot(s.normal, l) <= 0.0) continue;
    color += brdfCos(s.normal, v, l, s.roughness, s.albedo, s.f0) * e *
             visibility(i, s.position, s.normal, l, realReceiver);
  }
  return color;
}

// Differential rendering of a real surface without a trusted material (thesis Algorithm 4.8,
// Debevec 1998): the ratio of the white-Lambertian lighting with virtual shadows and the
// manipulated normal to the lighting of the unchanged real scene. The ambient terms carry the
// ambient occlusion `ao` (x: both worlds, y: real geometry only), so only the occlusion the
// virtual world adds darkens the camera image, and only its ambient share: direct light is
// occluded by the shadow maps.
vec3 shadowRatio(Surface s, vec3 originalNormal, vec2 ao) {
  // Prefiltered maps light each normal differently: the ambient term follows the normal.
  vec3 num = ambientRadiance(s.normal) * ao.x, den = ambientRadiance(originalNormal) * ao.y;
  for (int i = 0; i < uLightCount; ++i) {
    if (uLightType[i] == 3) {
      vec3 v = normalize(-s.position);
      num += areaLight(i, s, v, s.normal, false);
      den += areaLight(i, s, v, originalNormal, false);
      continue;
    }
    vec3 l;
    vec3 e = incident(i, s.position, l) / PI;
    // Real casters darken numerator and denominator alike: where real geometry already shadows
    // the surface, the camera image shows it and a virtual caster changes nothing.
    float realVis = 1.0, virtualVis = 1.0;
    int layer = uLightShadowLayer[i];
    if (layer >= 0) {
      virtualVis = shadowLookup(i, layer, s.position, s.normal, l, true);
      realVis = shadowLookup(i, layer + 1, s.position, originalNormal, l, true);
    }
    num += e * max(dot(s.normal, l), 0.0) * virtualVis * realVis;
    den += e * max(dot(originalNormal, l), 0.0) * realVis;
  }
  return mix(vec3(1.0), num / max(den, vec3(1e-6)), step(vec3(1e-6), den));
}

vec3 shadeReal(ivec2 px, Surface s, out float shadowFactor) {
  // Lit at its 3 x 3 median depth: a one-pixel depth island at a silhouette (depth from behind
  // the colour's edge) would take the shadow of what lies behind it (real_surface.glsl).
  float zRobust = realDepthMedian(px);
  if (zRobust > 0.0) s.position = backproject(vec2(px), zRobust);
  // The float normal (after manipulation), not the G-Buffer's 24-bit one: compared with the
  // original float normal, an untouched pixel's ratio is then exactly 1.
  s.normal = normalize(texelFetch(uRealNormal, px, 0).xyz);
  vec2 ao = texelFetch(uAmbientOcclusion, px, 0).rg;
  vec3 ratio = shadowRatio(s, normalize(texelFetch(uRealNormalOriginal, px, 0).xyz), ao);
  shadowFactor = clamp(dot(ratio, vec3(1.0 / 3.0)), 0.0, 1.0);
  uint region = s.id - 1u;
  // Relit: the camera albedo already holds the real geometry's occlusion; the ratio adds the rest.
  s.ao = ao.y > 0.0 ? ao.x / ao.y : 1.0;
  if (uRegionParams[region].z > 0.5) return shade(s, true);
  vec2 uv = (vec2(px) + 0.5) / vec2(textureSize(uCameraColor, 0));
  return cameraRadiance(uv, 0.0) * ratio;
}

Surface readGBuffer(ivec2 px) {
  vec4 a = texelFetch(uGb1, px, 0), b = texelFetch(uGb2, px, 0), c = texelFetch(uGb3, px, 0);
  Surface s;
  s.position = backproject(vec2(px), texelFetch(uGbDepth, px, 0).r);
  s.normal = unpackNormal24(a.rgb);
  s.roughness = a.a;
  s.albedo = b.rgb;
  s.id = uint(round(b.a * 255.0));
  s.f0 = c.rgb;
  s.ao = c.a;
  return s;
}

void main() {
  ivec2 px = ivec2(gl_FragCoord.xy);
  vec2 uv = (vec2(px) + 0.5) / vec2(textureSize(uCameraColor, 0));
  vec3 background = cameraRadiance(uv, 0.0);
  Surface g = readGBuffer(px);
  outShadow = 1.0;
  outReflectionWeight = vec4(0.0);
  outReflectionFallback = vec4(0.0);
  if (g.id == 0u) {  // no G-Buffer data: the camera image
    outColor = vec4(background, 1.0);
    return;
  }
  if (g.id < kFirstVirtualId) {
    outColor = vec4(shadeReal(px, g, outShadow), 1.0);
    outReflectionWeight.rgb = gReflectionWeight;
    outReflectionFallback.rgb = gReflectionFallback;
    return;
  }
  vec3 virtualColor = shade(g, false);
  vec3 weight = gReflectionWeight, fallback = gReflectionFallback;
  gReflectionWeight = gReflectionFallback = vec3(0.0);
  float coverage = texelFetch(uGbCoverage, px, 0).r;
  vec3 under = background;
  if (coverage < 1.0) {  // soft occlusion edge: blend with what lies under the virtual object
    Surface r;
    float ignored;
    if (realSurface(px, r)) under = shadeReal(px, r, ignored);
  }
  outColor = vec4(mix(under, virtualColor, coverage), 1.0);
  outReflectionWeight.rgb = mix(gReflectionWeight, weight, coverage);
  outReflectionFallback.rgb = mix(gReflectionFallback, fallback, coverage);
}
