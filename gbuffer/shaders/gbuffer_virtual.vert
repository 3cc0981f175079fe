#version 450 core
layout(location = 0) in vec3 aPosition;  // object frame
layout(location = 1) in vec3 aNormal;
layout(location = 2) in vec2 aUv;

uniform mat4 uObjectToCamera;  // object frame -> OpenCV camera frame
uniform mat3 uNormalToCamera;  // inverse transpose of its 3 x 3 part
uniform mat4 uClipFromCamera;  // gl_camera.hpp: the one OpenCV -> GL conversion

out vec3 vPosition;
out vec3 vNormal;
out vec2 vUv;

void main() {
  vec4 p = uObjectToCamera * vec4(aPosition, 1.0);
  vPosition = p.xyz;
  vNormal = uNormalToCamera * aNormal;
  vUv = aUv;
  gl_Position = uClipFromCamera * p;
}
