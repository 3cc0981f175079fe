#version 450 core
// HDR -> display: the display exposure, the camera response's forward, sRGB encoding. An
// untouched real pixel (its radiance is responseToRadiance(camera) / uExposure) comes out as the
// camera's pixel whatever the exposure.
#include "camera_response.glsl"
uniform sampler2D uHdr;
uniform float uExposure;
layout(location = 0) out vec4 outColor;
void main() {
  vec3 hdr = texelFetch(uHdr, ivec2(gl_FragCoord.xy), 0).rgb;
  outColor = vec4(linearToSrgb(responseToDisplay(max(hdr, vec3(0.0)) * uExposure)), 1.0);
}
