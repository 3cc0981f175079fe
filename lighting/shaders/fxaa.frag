#version 450 core
// FXAA (Lottes 2009, the simple "FXAA 3.11 console" style edge blend) on the display image,
// applied only near virtual objects so the camera image stays untouched.
uniform sampler2D uLdr;       // display-encoded colour, linear filtering
uniform sampler2D uCoverage;  // virtual coverage of the G-Buffer
layout(location = 0) out vec4 outColor;

float luma(vec3 c) { return dot(c, vec3(0.299, 0.587, 0.114)); }

void main() {
  ivec2 px = ivec2(gl_FragCoord.xy);
  vec2 texel = 1.0 / vec2(textureSize(uLdr, 0));
  vec2 uv = (vec2(px) + 0.5) * texel;
  vec3 c = texelFetch(uLdr, px, 0).rgb;
  float near = 0.0;
  for (int y = -1; y <= 1; ++y)
    for (int x = -1; x <= 1; ++x) near = max(near, texelFetch(uCoverage, px + ivec2(x, y), 0).r);
  if (near <= 0.0) { outColor = vec4(c, 1.0); return; }
  float lNW = luma(textureOffset(uLdr, uv, ivec2(-1, -1)).rgb);
  float lNE = luma(textureOffset(uLdr, uv, ivec2(1, -1)).rgb);
  float lSW = luma(textureOffset(uLdr, uv, ivec2(-1, 1)).rgb);
  float lSE = luma(textureOffset(uLdr, uv, ivec2(1, 1)).rgb);
  float lM = luma(c);
  float lMin = min(lM, min(min(lNW, lNE), min(lSW, lSE)));
  float lMax = max(lM, max(max(lNW, lNE), max(lSW, lSE)));
  if (lMax - lMin < max(0.0312, lMax * 0.125)) { outColor = vec4(c, 1.0); return; }
  vec2 dir = vec2(-((lNW + lNE) - (lSW + lSE)), (lNW + lSW) - (lNE + lSE));
  float reduce = max((lNW + lNE + lSW + lSE) * 0.25 * 0.125, 1.0 / 128.0);
  float scale = 1.0 / (min(abs(dir.x), abs(dir.y)) + reduce);
  dir = clamp(dir * scale, vec2(-8.0), vec2(8.0)) * texel;
  vec3 a = 0.5 * (texture(uLdr, uv + dir * (1.0 / 3.0 - 0.5)).rgb +
                  texture(uLdr, uv + dir * (2.0 / 3.0 - 0.5)).rgb);
  vec3 b = a * 0.5 + 0.25 * (texture(uLdr, uv - dir * 0.5).rgb + texture(uLdr, uv + dir * 0.5).rgb);
  float lB = luma(b);
  outColor = vec4((lB < lMin || lB > lMax) ? a : b, 1.0);
}
