// Cube-map face directions as lighting/cubemap.hpp defines them (OpenGL 4.6 table 8.19): face
// coordinates (s, t) in [0, 1], sc = 2s - 1, tc = 2t - 1; not normalised. For a fragment of a
// face rendered with layered rendering, st = gl_FragCoord.xy / faceSize (row 0 is t near 0).
vec3 cubeFaceDirection(int face, vec2 st) {
  vec2 c = 2.0 * st - 1.0;
  if (face == 0) return vec3(1.0, -c.y, -c.x);
  if (face == 1) return vec3(-1.0, -c.y, c.x);
  if (face == 2) return vec3(c.x, 1.0, c.y);
  if (face == 3) return vec3(c.x, -1.0, -c.y);
  if (face == 4) return vec3(c.x, -c.y, 1.0);
  return vec3(-c.x, -c.y, -1.0);
}
