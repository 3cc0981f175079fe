#version 450 core
// Distance from the point light over its range into the cube shadow map (point_shadows.hpp).
// Linear distance, not window depth: the polygon offset of the 2D maps does not apply, so the
// manipulated real cells (shadow_real.vert's uMaskMode 1: noisy real geometry in the virtual
// layer) are pushed back by 1 % of their distance instead.
in vec3 vFromLight;
uniform float uInverseRange;  // 1 / range, 1 / metres
uniform int uMaskMode;        // shadow_real.vert's; never set (0) for the virtual meshes

void main() {
  float push = uMaskMode == 1 ? 1.01 : 1.0;
  gl_FragDepth = min(length(vFromLight) * push * uInverseRange, 1.0);
}
