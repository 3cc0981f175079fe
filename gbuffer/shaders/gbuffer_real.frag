#version 450 core
#include "common.glsl"
#include "real_surface.glsl"

layout(location = 0) out vec4 gb1;  // octahedral normal (24 bit), roughness
layout(location = 1) out vec4 gb2;  // albedo, material id / 255
layout(location = 2) out vec4 gb3;  // f0, ambient occlusion
layout(location = 3) out float gbDepth;  // camera z, metres (0 = empty)
layout(location = 4) out float gbCoverage;  // virtual coverage (0 for real surfaces)

void main() {
  Surface s;
  if (!realSurface(ivec2(gl_FragCoord.xy), s)) discard;
  gb1 = vec4(packNormal24(s.normal), s.roughness);
  gb2 = vec4(s.albedo, float(s.id) / 255.0);
  gb3 = vec4(s.f0, s.ao);
  gbDepth = s.position.z;
  gbCoverage = 0.0;
  gl_FragDepth = windowDepth(s.position.z);
}
