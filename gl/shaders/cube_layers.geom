#version 450 core
// Layered rendering into the six faces of a cube map in one draw call: each invocation re-emits
// the full-screen triangle of fullscreen.vert to layer gl_InvocationID (= cube face, OpenGL order).
layout(triangles, invocations = 6) in;
layout(triangle_strip, max_vertices = 3) out;

flat out int vFace;

void main() {
  for (int i = 0; i < 3; ++i) {
    gl_Layer = gl_InvocationID;
    vFace = gl_InvocationID;
    gl_Position = gl_in[i].gl_Position;
    EmitVertex();
  }
  EndPrimitive();
}
