#version 450 core
// What gtao.frag samples, one RGBA32F texel per AO pixel (full-resolution pixel uScale * (x, y)),
// metres: x the nearest and -y the farthest camera z of any virtual surface, z the real depth
// after manipulation, w before (0: none).
// REAL_DEPTHS: the full-screen pass that writes all four (no virtual surface yet); otherwise the
// virtual meshes (gbuffer_virtual.vert) with GL_MIN blending into x and y only.
#ifdef REAL_DEPTHS
#include "common.glsl"
#include "real_surface.glsl"
uniform sampler2D uRealDepthOriginal;
uniform float uNoVirtual;
uniform int uScale;
layout(location = 0) out vec4 outSamples;
void main() {
  ivec2 px = min(ivec2(gl_FragCoord.xy) * uScale, textureSize(uRealDepth, 0) - 1);
  outSamples = vec4(uNoVirtual, uNoVirtual, texelFetch(uRealDepth, px, 0).r,
                    texelFetch(uRealDepthOriginal, px, 0).r);
}
#else
in vec3 vPosition;  // camera frame
layout(location = 0) out vec4 outSamples;
void main() { outSamples = vec4(vPosition.z, -vPosition.z, 0.0, 0.0); }
#endif
