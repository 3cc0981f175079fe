#version 450 core
// The far-plane quad of one camera frame (docs/design.md section 9.3), probe-relative world coordinates, as a
// triangle strip of four vertices; uv = normalised image coordinate (0, 0) at the top-left pixel
// edge (stitchingGeometry corner order).
uniform vec3 uCorners[4];
out vec2 gUv;

void main() {
  gUv = vec2(float(gl_VertexID & 1), float(gl_VertexID >> 1));
  gl_Position = vec4(uCorners[gl_VertexID], 1.0);
}
