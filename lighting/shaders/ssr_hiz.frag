#version 450 core
// One level of the hierarchical minimum-depth buffer of the screen-space reflections
// (screen_space_reflections.hpp). Level 0 copies the G-Buffer depth (metres; empty pixels become
// 1e30, far behind everything); level l takes the minimum of the texels of level l - 1 under
// its texel (3 per axis where level l - 1 has an odd size, so no texel is skipped). uSource's
// base level is the level read, so texelFetch reads its lod 0.
uniform sampler2D uSource;
uniform int uLevel;
layout(location = 0) out float outDepth;

void main() {
  ivec2 px = ivec2(gl_FragCoord.xy);
  if (uLevel == 0) {
    float z = texelFetch(uSource, px, 0).r;
    outDepth = z > 0.0 ? z : 1e30;
    return;
  }
  ivec2 last = textureSize(uSource, 0) - 1;
  // The odd last row or column of level l - 1 folds into the last texel of level l.
  ivec2 extra = ivec2(equal(2 * px + 2, last));
  float m = 1e30;
  for (int y = 0; y <= 1 + extra.y; ++y) {
    for (int x = 0; x <= 1 + extra.x; ++x) {
      m = min(m, texelFetch(uSource, min(2 * px + ivec2(x, y), last), 0).r);
    }
  }
  outDepth = m;
}
