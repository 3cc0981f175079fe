#version 450 core
// Stitching alpha (docs/design.md section 9.3, thesis 4.5): V = -1 + 2 uv, R = V.V, A = clamp(min(1 - R, 1) B, 0, 1);
// the blend state (glBlendFuncSeparate(SRC_ALPHA, ONE_MINUS_SRC_ALPHA, ONE, ONE_MINUS_SRC_ALPHA))
// then gives C = A c + (1 - A) C and alpha = A + (1 - A) alpha. uv interpolates perspective-correctly
// over the planar quad, on which image coordinates are affine: it is the texel's exact image point.
uniform sampler2D uImage;
uniform float uBias;

in vec2 vUv;
out vec4 oColor;

void main() {
  vec2 v = 2.0 * vUv - 1.0;
  float a = clamp(min(1.0 - dot(v, v), 1.0) * uBias, 0.0, 1.0);
  if (a <= 0.0) discard;
  oColor = vec4(texture(uImage, vUv).rgb, a);
}
