#version 450 core
// Ground-truth-based ambient occlusion over the differential G-Buffer (docs/design.md section 7;
// Jimenez et al. 2016, "Practical Real-Time Strategies for Accurate Indirect Occlusion"): per
// pixel, `uDirections` slices through the view vector, a horizon search of `uSteps` samples to
// each side within the world-space radius `uRadius`, and the cosine-weighted visibility of each
// slice integrated in closed form (the paper's inner integral; gamma is the angle of the normal
// projected into the slice, theta the angle from the view vector):
//   int_{h1}^{h2} cos(theta - gamma) |sin theta| dtheta = Phi(h1) + Phi(h2),
//   Phi(h) = (-cos(2h - gamma) + cos(gamma) + 2 h sin(gamma)) / 4  (h < 0 on side 1).
// Two occlusion terms per pixel (the differential rule, ambient_occlusion.hpp):
//   x: both worlds: the real surfaces after manipulation (a heightfield, as in GTAO: everything
//      behind a sample along its camera ray is solid) and the virtual objects, which are solid only
//      between their nearest and farthest surface along each camera ray (uSamples.xy), so a
//      floating object leaves the sky behind it visible. Virtual occlusion inside the horizons is
//      kept as a 64-sector mask whose sectors have equal cosine-weighted measure.
//   y: real geometry only: the original real depth and normals, horizons only.
// Where nothing distinguishes them (no virtual extent and no manipulated depth among the samples,
// the same receiver) y is x itself, so a ratio x / y is exactly 1 there.
#include "common.glsl"
#include "real_surface.glsl"

uniform sampler2D uGb1, uGb2, uGbDepth;
uniform sampler2D uRealNormalOriginal;  // RGB32F, camera frame, before manipulation
// RGBA32F per AO pixel (full-resolution pixel uScale * (x, y)), metres (ao_extent.frag): nearest
// virtual z, -(farthest virtual z) (both >= kNoVirtual: none), real z after manipulation, real z
// before (0: none).
uniform sampler2D uSamples;
uniform float uRadius;                  // world-space search radius, metres
uniform int uDirections;                // slices per pixel
uniform int uSteps;                     // samples per side of a slice
uniform float uIntensity;               // share of the occlusion applied, in [0, 1]
uniform int uScale;                     // AO pixel (x, y) is full-resolution pixel uScale * (x, y)
uniform float uMinThickness;            // metres: open virtual surfaces count as this thick

// x, y: the two terms; z: the receiver's G-Buffer depth, negative on virtual surfaces, 0 empty
// (the upsample's guide).
layout(location = 0) out vec4 outAo;

const float kPi = 3.14159265358979;
const float kNoVirtual = 1e29;  // uSamples.x at or above it: no virtual surface

struct Receiver {
  vec3 p;  // camera frame, metres
  vec3 n;  // unit
};

// A slice: directions theta in [-pi, pi] from the view vector, positive towards the slice's
// screen direction (side 2), negative on side 1.
struct Slice {
  vec3 v;        // view vector (receiver to camera)
  vec3 t;        // unit vector in the slice plane orthogonal to v, towards +direction
  float gamma;   // angle of the projected normal from v
  float weight;  // length of the projected normal
  float sideMeasure;  // Phi(gamma - pi/2): measure of side 1
  float total;        // measure of the whole slice hemisphere
};

float phi(float h, float gamma) {
  return 0.25 * (-cos(2.0 * h - gamma) + cos(gamma) + 2.0 * h * sin(gamma));
}

// Cumulative cosine-weighted measure from the slice's start (gamma - pi/2) to theta.
float cumulative(Slice s, float theta) {
  return theta < 0.0 ? s.sideMeasure - phi(theta, s.gamma) : s.sideMeasure + phi(theta, s.gamma);
}

uint bitRange32(int lo, int hi) {
  if (hi < lo) return 0u;
  uint upper = hi >= 31 ? 0xffffffffu : ((1u << uint(hi + 1)) - 1u);
  return upper & ~((1u << uint(lo)) - 1u);
}

// Sectors lo..hi (clamped to 0..63) of a 64-sector mask.
uvec2 bitRange(int lo, int hi) {
  lo = max(lo, 0);
  hi = min(hi, 63);
  return uvec2(bitRange32(lo, min(hi, 31)), bitRange32(max(lo - 32, 0), hi - 32));
}

// Sectors whose centres lie between the cumulative measures a <= b.
uvec2 sectors(Slice s, float a, float b) {
  float scale = 64.0 / s.total;
  return bitRange(int(ceil(a * scale - 0.5)), int(floor(b * scale - 0.5)));
}

Slice makeSlice(Receiver r, vec2 pixel, vec2 dir) {
  Slice s;
  s.v = normalize(-r.p);
  vec3 q = backproject(pixel + dir, 1.0);
  s.t = normalize(q - dot(q, s.v) * s.v);
  vec3 axis = cross(s.v, s.t);
  vec3 np = r.n - axis * dot(r.n, axis);
  s.weight = length(np);
  s.gamma = clamp(atan(dot(np, s.t), dot(np, s.v)), -0.5 * kPi, 0.5 * kPi);
  s.sideMeasure = phi(s.gamma - 0.5 * kPi, s.gamma);
  s.total = s.sideMeasure + phi(s.gamma + 0.5 * kPi, s.gamma);
  return s;
}

// Angle from the view vector of the direction from the receiver to q, on side `side` (+1, -1).
float angleTo(Receiver r, Slice s, vec3 q, float side) {
  return side * acos(clamp(dot(normalize(q - r.p), s.v), -1.0, 1.0));
}

// The camera-depth interval [a, b] of the ray through `pixel` (z = 1 point `b1`) inside the
// sphere of radius uRadius around the receiver; empty when a > b.
vec2 insideRadius(Receiver r, vec3 b1) {
  float A = dot(b1, b1), B = dot(b1, r.p), C = dot(r.p, r.p) - uRadius * uRadius;
  float disc = B * B - A * C;
  if (disc < 0.0) return vec2(1.0, 0.0);
  float root = sqrt(disc);
  return vec2((B - root) / A, (B + root) / A);
}

// Visible (x) and total (y) weighted measure of the slices around receiver r. `allGeometry`:
// both worlds; else the original real geometry. `distinct` is set when a sample differs between
// the two (a virtual extent or a manipulated depth within reach). Real horizons are tracked as
// the cosine of their angle from v (one acos per side, as in GTAO).
// `ao`: the receiver's AO pixel; samples are AO pixels, at full-resolution pixel uScale * q.
vec2 occlusion(Receiver r, ivec2 ao, bool allGeometry, vec2 jitter, out bool distinct) {
  distinct = false;
  ivec2 size = textureSize(uSamples, 0);
  float reach = uRadius * uIntrinsics.x / (r.p.z * float(uScale));  // AO pixels
  float radius2 = uRadius * uRadius;
  vec2 sum = vec2(0.0);
  for (int d = 0; d < uDirections; ++d) {
    float angle = (float(d) + jitter.x) * kPi / float(uDirections);
    vec2 dir = vec2(cos(angle), sin(angle));
    Slice s = makeSlice(r, vec2(ao * uScale), dir);
    // Side 1 (-dir): theta = -acos(c), side 2 (+dir): theta = acos(c); the horizon is the largest c.
    vec2 horizonCos = vec2(cos(s.gamma - 0.5 * kPi), cos(s.gamma + 0.5 * kPi));
    uvec2 virtualMask = uvec2(0u);
    for (int side = 0; side < 2; ++side) {
      float sign = side == 0 ? -1.0 : 1.0;
      for (int k = 0; k < uSteps; ++k) {
        float dist = max((float(k) + jitter.y) / float(uSteps) * reach, 1.0);
        ivec2 q = ivec2(round(vec2(ao) + sign * dir * dist));
        if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, size))) break;
        if (q == ao) continue;
        vec4 texel = texelFetch(uSamples, q, 0);  // near, -far virtual; real z; original z
        float z = texel.w;
        if (allGeometry) {
          z = texel.z;
          distinct = distinct || texel.z != texel.w;
        }
        vec3 b1 = backproject(vec2(q * uScale), 1.0);
        if (z > 0.0) {
          vec3 w = b1 * z - r.p;
          float l2 = dot(w, w);
          if (l2 <= radius2) horizonCos[side] = max(horizonCos[side], dot(w, s.v) * inversesqrt(l2));
        }
        if (allGeometry && texel.x < kNoVirtual) {
          vec2 span = insideRadius(r, b1);
          float za = max(texel.x, span.x), zb = min(max(-texel.y, texel.x + uMinThickness), span.y);
          if (za <= zb) {
            distinct = true;
            float ta = angleTo(r, s, b1 * za, sign), tb = angleTo(r, s, b1 * zb, sign);
            float ca = cumulative(s, clamp(min(ta, tb), s.gamma - 0.5 * kPi, s.gamma + 0.5 * kPi));
            float cb = cumulative(s, clamp(max(ta, tb), s.gamma - 0.5 * kPi, s.gamma + 0.5 * kPi));
            virtualMask |= sectors(s, ca, cb);
          }
        }
      }
    }
    float c1 = cumulative(s, -acos(clamp(horizonCos.x, -1.0, 1.0)));
    float c2 = cumulative(s, acos(clamp(horizonCos.y, -1.0, 1.0)));
    uvec2 hidden = virtualMask & sectors(s, c1, c2);
    float visible = max(c2 - c1 - float(bitCount(hidden.x) + bitCount(hidden.y)) * s.total / 64.0, 0.0);
    sum += s.weight * vec2(visible, s.total);
  }
  return sum;
}

float ambientOcclusion(vec2 measure) {
  float ao = measure.y > 0.0 ? clamp(measure.x / measure.y, 0.0, 1.0) : 1.0;
  return 1.0 - uIntensity * (1.0 - ao);
}

// A 4 x 4 pattern of slice rotations and step offsets, so the upsample's neighbourhood sees all
// of them.
vec2 jitterAt(ivec2 p) {
  const float bayer[16] = float[16](0., 8., 2., 10., 12., 4., 14., 6., 3., 11., 1., 9., 15., 7., 13., 5.);
  int i = (p.x & 3) + 4 * (p.y & 3);
  return vec2((bayer[i] + 0.5) / 16.0, (bayer[(i + 5) & 15] + 0.5) / 16.0);
}

// A real surface point; an unknown normal ((0, 0, 0)) faces the camera.
Receiver realReceiver(ivec2 px, float z, vec3 n) {
  vec3 p = backproject(vec2(px), z);
  return Receiver(p, dot(n, n) > 0.25 ? normalize(n) : normalize(-p));
}

void main() {
  ivec2 ao = ivec2(gl_FragCoord.xy);
  ivec2 px = min(ao * uScale, textureSize(uGbDepth, 0) - 1);
  uint id = uint(round(texelFetch(uGb2, px, 0).a * 255.0));
  outAo = vec4(1.0, 1.0, 0.0, 1.0);
  if (id == 0u) return;
  float zGBuffer = texelFetch(uGbDepth, px, 0).r;
  outAo.z = id >= kFirstVirtualId ? -zGBuffer : zGBuffer;
  vec2 jitter = jitterAt(ivec2(gl_FragCoord.xy));
  Receiver all;
  if (id >= kFirstVirtualId) {
    all = Receiver(backproject(vec2(px), zGBuffer), unpackNormal24(texelFetch(uGb1, px, 0).rgb));
  } else {
    all = realReceiver(px, texelFetch(uRealDepth, px, 0).r, texelFetch(uRealNormal, px, 0).xyz);
  }
  bool distinct;
  outAo.x = ambientOcclusion(occlusion(all, ao, true, jitter, distinct));
  float zOriginal = texelFetch(uSamples, ao, 0).w;
  if (!(zOriginal > 0.0)) return;
  Receiver real = realReceiver(px, zOriginal, texelFetch(uRealNormalOriginal, px, 0).xyz);
  bool sameReceiver = id < kFirstVirtualId && real.p == all.p && real.n == all.n;
  if (sameReceiver && !distinct) {
    outAo.y = outAo.x;
  } else {
    bool ignored;
    outAo.y = ambientOcclusion(occlusion(real, ao, false, jitter, ignored));
  }
}
