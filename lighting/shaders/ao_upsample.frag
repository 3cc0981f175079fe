#version 450 core
// Depth-aware (joint bilateral) upsample and denoise of gtao.frag's two occlusion terms to full
// resolution (docs/design.md section 7): the 3 x 3 AO pixels around the pixel being filled, each
// standing for full-resolution pixel uScale * (x, y), weighted by distance, by how far its
// surface point lies off the tangent plane of the pixel being filled (relative to depth) and by
// the angle between their normals, and only from surfaces of the same world (real or virtual). Both terms take
// the same weights, so equal terms stay equal. Writes the terms (x: both worlds, y: real geometry
// only) and GB3.a = x, the G-Buffer's AO.
#include "common.glsl"

uniform sampler2D uAo;  // RGBA16F, gtao.frag's output (z: receiver depth, < 0 virtual, 0 empty)
uniform sampler2D uGb1, uGb2, uGbDepth;
uniform int uScale;  // full-resolution pixels per AO pixel (1 or 2)

layout(location = 0) out vec2 outAo;
layout(location = 1) out vec4 outGb3;  // only .a is written (colour mask)

const float kPlaneTolerance = 0.01;  // distance off the plane per metre of depth, one e-fold

void main() {
  ivec2 px = ivec2(gl_FragCoord.xy);
  outAo = vec2(1.0);
  outGb3 = vec4(1.0);
  float z = texelFetch(uGbDepth, px, 0).r;
  if (!(z > 0.0)) return;
  // The guide depth carries the world as its sign.
  float guide = texelFetch(uGb2, px, 0).a * 255.0 > float(kFirstVirtualId) - 0.5 ? -z : z;
  vec3 p = backproject(vec2(px), z), n = unpackNormal24(texelFetch(uGb1, px, 0).rgb);
  ivec2 aoSize = textureSize(uAo, 0);
  ivec2 base = (px + uScale / 2) / uScale - 1;
  float sigma = float(uScale);
  vec3 sum = vec3(0.0);  // weighted x, y and the weight
  // Without a weighted sample: the nearest sample of the same world; a virtual pixel without
  // one (a one-pixel rim) stays unoccluded rather than take the occlusion of the real surface
  // behind it (a dark speckle on the silhouette).
  vec2 nearest = vec2(1.0);
  float nearestDistance = 1e9;
  for (int dy = 0; dy < 3; ++dy) {
    for (int dx = 0; dx < 3; ++dx) {
      ivec2 a = clamp(base + ivec2(dx, dy), ivec2(0), aoSize - 1);
      vec4 t = texelFetch(uAo, a, 0);
      vec2 d = vec2(a * uScale - px) / sigma;
      bool sameWorld = t.z * guide > 0.0;
      if ((sameWorld || guide > 0.0) && dot(d, d) < nearestDistance) {
        nearestDistance = dot(d, d);
        nearest = t.xy;
      }
      if (!sameWorld) continue;  // empty, or the other world
      float dz = dot(n, backproject(vec2(a * uScale), abs(t.z)) - p) / (kPlaneTolerance * z);
      vec3 np = unpackNormal24(texelFetch(uGb1, min(a * uScale, textureSize(uGb1, 0) - 1), 0).rgb);
      float c = max(dot(n, np), 0.0), c2 = c * c, c4 = c2 * c2;
      float w = exp(-0.5 * dot(d, d) - dz * dz) * c4 * c4;  // cos^8 of the normals' angle
      sum += w * vec3(t.xy, 1.0);
    }
  }
  outAo = sum.z > 1e-6 ? sum.xy / sum.z : nearest;
  outGb3 = vec4(0.0, 0.0, 0.0, outAo.x);
}
