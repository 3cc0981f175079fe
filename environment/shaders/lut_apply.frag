#version 450 core
// The lookup-texture method (docs/design.md section 9.2): every texel of the six faces (cube_layers.geom) fetches
// its texture coordinate into the camera image from the LUT (nearest, at the texel's own
// direction) and the image bilinearly (clamp-to-edge = the CPU path's replicated border).
#include "cube_face.glsl"

uniform samplerCube uLut;
uniform sampler2D uImage;
uniform int uFaceSize;

flat in int vFace;
out vec4 oColor;

void main() {
  vec2 uv = texture(uLut, cubeFaceDirection(vFace, gl_FragCoord.xy / float(uFaceSize))).rg;
  oColor = vec4(texture(uImage, uv).rgb, 1.0);
}
