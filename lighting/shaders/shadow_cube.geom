#version 450 core
// Point-light shadow casters into the six faces of one cube of the cube-map array in one draw
// (point_shadows.hpp): each triangle is emitted to every face whose frustum it may meet (most
// meet one), as layer uFirstLayer + face. One invocation per triangle loops over the faces: on
// llvmpipe six invocations per triangle cost six times as much and most emit nothing. The vertex
// stage (shadow_mesh.vert or shadow_real.vert) gives positions in the light-centred camera frame
// (w = 1).
layout(triangles) in;
layout(triangle_strip, max_vertices = 18) out;

uniform mat4 uFaceClip[6];  // light-centred frame -> clip space of face f (cube_faces.hpp)
uniform int uFirstLayer;    // 6 x cube index

out vec3 vFromLight;  // metres, light-centred frame

void main() {
  vec3 p[3];
  for (int i = 0; i < 3; ++i) p[i] = gl_in[i].gl_Position.xyz / gl_in[i].gl_Position.w;
  for (int f = 0; f < 6; ++f) {
    vec4 c[3];
    for (int i = 0; i < 3; ++i) c[i] = uFaceClip[f] * vec4(p[i], 1.0);
    bool outside = false;
    for (int k = 0; k < 3; ++k) {
      outside = outside || (c[0][k] > c[0].w && c[1][k] > c[1].w && c[2][k] > c[2].w) ||
                (c[0][k] < -c[0].w && c[1][k] < -c[1].w && c[2][k] < -c[2].w);
    }
    if (outside) continue;
    for (int i = 0; i < 3; ++i) {
      gl_Layer = uFirstLayer + f;
      vFromLight = p[i];
      gl_Position = c[i];
      EmitVertex();
    }
    EndPrimitive();
  }
}
