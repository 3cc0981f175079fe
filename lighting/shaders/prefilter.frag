#version 450 core
// Filtered importance sampling of a cube map (Krivanek and Colbert 2008), one output texel per
// fragment, all six faces in one draw (cube_layers.geom). The sample set (tangent-space
// direction, weight, source lod) is the CPU reference's (ibl.hpp FilterSample), so the CPU and
// GL prefilters differ only in the texture filtering. The sets of all levels share one buffer,
// written before the draws (a buffer rewritten between draws was read by llvmpipe with its last
// content). uSampleCount = 0: one fetch at uLod along
// the texel direction (the roughness-0 level).
#include "cube_face.glsl"

struct FilterSample {
  vec4 directionWeight;  // xyz: unit l in the tangent frame, w: weight
  vec4 lod;              // x: source mip level
};
layout(std430, binding = 0) readonly buffer Samples { FilterSample uSamples[]; };

uniform samplerCube uEnvironment;
uniform int uSampleOffset;  // this draw's set starts at uSamples[uSampleOffset]
uniform int uSampleCount;
uniform int uFaceSize;
uniform float uLod;

flat in int vFace;
out vec4 oColor;

void main() {
  vec3 n = normalize(cubeFaceDirection(vFace, gl_FragCoord.xy / float(uFaceSize)));
  if (uSampleCount == 0) {
    oColor = vec4(textureLod(uEnvironment, n, uLod).rgb, 1.0);
    return;
  }
  // Tangent frame as filterTangentFrame (ibl.cpp).
  vec3 up = abs(n.z) < 0.999 ? vec3(0.0, 0.0, 1.0) : vec3(1.0, 0.0, 0.0);
  vec3 t = normalize(cross(up, n));
  vec3 b = cross(n, t);
  vec3 sum = vec3(0.0);
  float total = 0.0;
  for (int i = 0; i < uSampleCount; ++i) {
    vec4 s = uSamples[uSampleOffset + i].directionWeight;
    vec3 l = t * s.x + b * s.y + n * s.z;
    sum += textureLod(uEnvironment, l, uSamples[uSampleOffset + i].lod.x).rgb * s.w;
    total += s.w;
  }
  oColor = vec4(sum / total, 1.0);
}
