#version 450 core
// Real geometry as casters: a grid over the conditioned depth, `uStep` pixels per cell, two
// triangles per cell, drawn without attributes. Cells with an invalid corner or a depth jump
// (PEAC gate, 0.04 z + 0.02 m) collapse to a point and draw nothing.
#include "common.glsl"
uniform sampler2D uDepthForShadow;
uniform int uStep;
uniform ivec2 uCells;
uniform mat4 uLightClipFromCamera;
// Manipulated pixels (heightfields) also cast into the virtual-caster layer (uMaskMode 1: masked
// cells only, from the manipulated depth): a bump's shadow is a change the camera never saw. The
// real-caster layer (uMaskMode 0: every cell) is drawn from the original depth.
uniform sampler2D uManipulationMask;
uniform int uMaskMode;
void main() {
  int cell = gl_VertexID / 6;
  int corner = gl_VertexID % 6;
  ivec2 c = ivec2(cell % uCells.x, cell / uCells.x);
  const ivec2 offsets[6] = ivec2[6](ivec2(0, 0), ivec2(1, 0), ivec2(0, 1), ivec2(1, 0),
                                    ivec2(1, 1), ivec2(0, 1));
  ivec2 size = textureSize(uDepthForShadow, 0) - 1;
  float z00 = texelFetch(uDepthForShadow, min(c * uStep, size), 0).r;
  float z10 = texelFetch(uDepthForShadow, min((c + ivec2(1, 0)) * uStep, size), 0).r;
  float z01 = texelFetch(uDepthForShadow, min((c + ivec2(0, 1)) * uStep, size), 0).r;
  float z11 = texelFetch(uDepthForShadow, min((c + ivec2(1, 1)) * uStep, size), 0).r;
  float lo = min(min(z00, z10), min(z01, z11)), hi = max(max(z00, z10), max(z01, z11));
  bool valid = lo > 0.0 && hi - lo <= 0.04 * lo + 0.02;
  // Only cells manipulated at all four corners: a rim cell would tie the ideal heightfield to
  // the noisy real depth beside it and shadow the rim in isolated dots.
  float m = min(min(texelFetch(uManipulationMask, min(c * uStep, size), 0).r,
                    texelFetch(uManipulationMask, min((c + ivec2(1, 0)) * uStep, size), 0).r),
                min(texelFetch(uManipulationMask, min((c + ivec2(0, 1)) * uStep, size), 0).r,
                    texelFetch(uManipulationMask, min((c + ivec2(1, 1)) * uStep, size), 0).r));
  valid = valid && (uMaskMode == 0 || m > 0.5);
  ivec2 px = min((c + offsets[corner]) * uStep, size);
  float z = texelFetch(uDepthForShadow, px, 0).r;
  vec3 p = backproject(vec2(px), valid ? z : 1.0);
  gl_Position = valid ? uLightClipFromCamera * vec4(p, 1.0) : vec4(2.0, 2.0, 2.0, 1.0);
}
