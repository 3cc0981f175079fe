#version 450 core
// HDR -> display: exposure, tone mapping, sRGB encoding.
#include "tonemap.glsl"
uniform sampler2D uHdr;
uniform float uExposure;
layout(location = 0) out vec4 outColor;
void main() {
  vec3 hdr = texelFetch(uHdr, ivec2(gl_FragCoord.xy), 0).rgb;
  outColor = vec4(linearToSrgb(toneMap(max(hdr, vec3(0.0)) * uExposure)), 1.0);
}
