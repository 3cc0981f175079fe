#version 450 core
// Layered rendering of the far-plane quad: each invocation projects the triangle with one cube
// face's 90-degree view-projection from the probe (cubeFaceViewProjections) into gl_Layer.
layout(triangles, invocations = 6) in;
layout(triangle_strip, max_vertices = 3) out;

uniform mat4 uFaceViewProjection[6];
in vec2 gUv[];
out vec2 vUv;

void main() {
  for (int i = 0; i < 3; ++i) {
    gl_Layer = gl_InvocationID;
    vUv = gUv[i];
    gl_Position = uFaceViewProjection[gl_InvocationID] * gl_in[i].gl_Position;
    EmitVertex();
  }
  EndPrimitive();
}
