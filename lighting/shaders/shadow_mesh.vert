#version 450 core
// Virtual casters into a shadow map layer.
layout(location = 0) in vec3 aPosition;
uniform mat4 uLightClipFromObject;
void main() { gl_Position = uLightClipFromObject * vec4(aPosition, 1.0); }
