// Shared GLSL of the differential G-Buffer (docs/design.md section 6).
// Positions and normals are in the OpenCV camera frame (x right, y down, z forward, metres);
// window pixel (u, v) is image pixel (u, v), row 0 at the top (see gl_camera.hpp).

// Octahedral normal encoding (Cigolle et al., "A survey of efficient representations for
// independent unit vectors", JCGT 2014), 12 bits per coordinate packed into three bytes.
vec2 octWrap(vec2 v) {
  return (1.0 - abs(v.yx)) * vec2(v.x >= 0.0 ? 1.0 : -1.0, v.y >= 0.0 ? 1.0 : -1.0);
}
vec2 octEncode(vec3 n) {
  n /= abs(n.x) + abs(n.y) + abs(n.z);
  return n.z >= 0.0 ? n.xy : octWrap(n.xy);
}
vec3 octDecode(vec2 e) {
  vec3 n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
  float t = max(-n.z, 0.0);
  n.x += n.x >= 0.0 ? -t : t;
  n.y += n.y >= 0.0 ? -t : t;
  return normalize(n);
}
vec3 packNormal24(vec3 n) {
  uvec2 q = uvec2(round(clamp(octEncode(n) * 0.5 + 0.5, 0.0, 1.0) * 4095.0));
  return vec3(float(q.x >> 4u), float(((q.x & 15u) << 4u) | (q.y >> 8u)), float(q.y & 255u)) /
         255.0;
}
vec3 unpackNormal24(vec3 c) {
  uvec3 b = uvec3(round(c * 255.0));
  uvec2 q = uvec2((b.x << 4u) | (b.y >> 4u), ((b.y & 15u) << 8u) | b.z);
  return octDecode(vec2(q) / 4095.0 * 2.0 - 1.0);
}

// Material ids of GB2.a: 0 empty, 1..63 real region (id - 1), 64..255 virtual object (id - 64).
const uint kFirstVirtualId = 64u;

// Camera intrinsics of the output image.
uniform vec4 uIntrinsics;  // fx, fy, cx, cy (pixels)
vec3 backproject(vec2 pixel, float z) {
  return vec3((pixel.x - uIntrinsics.z) / uIntrinsics.x * z,
              (pixel.y - uIntrinsics.w) / uIntrinsics.y * z, z);
}
// Window depth in [0, 1] of camera depth z, the depth clipFromCamera() produces.
uniform vec2 uDepthMapping;  // (f + n) / (f - n), 2 f n / (f - n)
float windowDepth(float z) { return 0.5 * (uDepthMapping.x - uDepthMapping.y / z) + 0.5; }
