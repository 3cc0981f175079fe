#pragma once
// SIMD helpers of the guided filter (guided_filter.cpp), private to it: the packed pixel types and
// their register forms (GCC / Clang vector types), unaligned loads and stores, transposes, and the
// run-time dispatch of a kernel to its AVX2 or its baseline build. The filter's kernels are
// written against these; every form does the same operations in the same order, so results do
// not depend on the form (nor on the CPU).

#include <cstring>
#include <type_traits>

#include <opencv2/core/utility.hpp>

// The kernels are written as small inline pieces that must end up in one function (so that the
// AVX2 build of a kernel is AVX2 code throughout, see callAvx2); GCC and Clang are told so.
#if defined(__GNUC__)
#define GEOMR_GF_INLINE inline __attribute__((always_inline))
#define GEOMR_GF_LAMBDA_INLINE __attribute__((always_inline))
#else
#define GEOMR_GF_INLINE inline
#define GEOMR_GF_LAMBDA_INLINE
#endif
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#define GEOMR_GF_AVX2_DISPATCH 1
#endif

namespace geomr::guided_filter_simd {
// Internal linkage, as when these lived in guided_filter.cpp, the one file that includes this
// header: GCC then compiles the kernels to the same instructions as before the move, while with
// external linkage its inlining into the baseline build changed.
namespace {

/// Channel sums of one pixel as stored: D4 for (v, vp, vp^2, unused) or (d, a, b, unused), D6
/// for a guided box's (v, vI, vp, vII) and (vIp, unused). Plain doubles in memory; arithmetic
/// goes through the register forms below.
struct D2 {
  double v[2];
};
struct D4 {
  double v[4];
};
struct D6 {
  D4 a;
  D2 b;
};

// Arithmetic on packed pixels, in register forms built on the vector types of GCC (12 and later)
// and Clang. Which forms a kernel uses is its template parameter V. In the AVX2 build of a kernel
// (V true) a pixel's four doubles are one AVX2 register, so one step of a sliding sum advances
// all its channels at once, and the per-pixel loops run on four pixels at a time. The baseline
// build (V false) uses two-double vectors and plain per-pixel code instead: GCC lowers 32-byte
// vectors through memory without AVX, which made it three times slower. Loops on floats use float
// vectors in both builds (VecF). Memory is only accessed through memcpy (unaligned loads and
// stores), so the AVX2 code never assumes an alignment the allocations lack. Every form does the
// same operations in the same order, so results do not depend on the form. Other compilers get
// the plain structs as register forms.
#if (defined(__clang__) || (defined(__GNUC__) && __GNUC__ >= 12)) && !defined(GEOMR_GF_NO_VECTOR)
#define GEOMR_GF_VECTOR 1  // GEOMR_GF_NO_VECTOR builds the scalar forms only (to test them)
// GCC and Clang note that passing 32-byte vectors by value differs between SSE2 and AVX code;
// these helpers are always inlined into one kernel, so no call crosses that boundary.
#pragma GCC diagnostic ignored "-Wpsabi"
typedef double V2d __attribute__((vector_size(16)));
typedef double V4d __attribute__((vector_size(32)));
typedef long long V4l __attribute__((vector_size(32)));
typedef float V4f __attribute__((vector_size(16)));
typedef int V4i __attribute__((vector_size(16)));
typedef unsigned char V4b __attribute__((vector_size(4)));
// Eight floats: one AVX2 register (the vector forms only run in the AVX2 build).
typedef float V8f __attribute__((vector_size(32)));
typedef int V8i __attribute__((vector_size(32)));
typedef unsigned char V8b __attribute__((vector_size(8)));
/// Float vectors of a build: eight lanes in the AVX2 build, four (one SSE2 register, which GCC
/// handles well, unlike four doubles) in the baseline build. Loops on floats only use these in
/// both builds.
template <bool V>
using VecF = std::conditional_t<V, V8f, V4f>;
template <bool V>
using VecI = std::conditional_t<V, V8i, V4i>;
template <bool V>
using VecB = std::conditional_t<V, V8b, V4b>;

template <class V, class T>
GEOMR_GF_INLINE V loadV(const T* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class V, class T>
GEOMR_GF_INLINE void storeV(T* p, const V& v) {
  std::memcpy(p, &v, sizeof v);
}
/// mask ? a : b per lane (mask lanes all ones or zero); a blend instruction where there is one.
GEOMR_GF_INLINE V4d selectV(const V4l& mask, const V4d& a, const V4d& b) { return mask ? a : b; }
GEOMR_GF_INLINE V4f selectV(const V4i& mask, const V4f& a, const V4f& b) { return mask ? a : b; }
GEOMR_GF_INLINE V8f selectV(const V8i& mask, const V8f& a, const V8f& b) { return mask ? a : b; }

/// Four pixels' D4 (rows) to four channels of four pixels (columns), and back.
GEOMR_GF_INLINE void transpose4(V4d& r0, V4d& r1, V4d& r2, V4d& r3) {
  const V4d t0 = __builtin_shufflevector(r0, r1, 0, 4, 2, 6);
  const V4d t1 = __builtin_shufflevector(r0, r1, 1, 5, 3, 7);
  const V4d t2 = __builtin_shufflevector(r2, r3, 0, 4, 2, 6);
  const V4d t3 = __builtin_shufflevector(r2, r3, 1, 5, 3, 7);
  r0 = __builtin_shufflevector(t0, t2, 0, 1, 4, 5);
  r1 = __builtin_shufflevector(t1, t3, 0, 1, 4, 5);
  r2 = __builtin_shufflevector(t0, t2, 2, 3, 6, 7);
  r3 = __builtin_shufflevector(t1, t3, 2, 3, 6, 7);
}

/// Four pixels' four floats (rows) to four lanes of each of four pixels (columns): c0..c3 then hold
/// the first..last value of the four rows.
GEOMR_GF_INLINE void transpose4(V4f& c0, V4f& c1, V4f& c2, V4f& c3) {
  const V4f t0 = __builtin_shufflevector(c0, c1, 0, 4, 1, 5);
  const V4f t1 = __builtin_shufflevector(c0, c1, 2, 6, 3, 7);
  const V4f t2 = __builtin_shufflevector(c2, c3, 0, 4, 1, 5);
  const V4f t3 = __builtin_shufflevector(c2, c3, 2, 6, 3, 7);
  c0 = __builtin_shufflevector(t0, t2, 0, 1, 4, 5);
  c1 = __builtin_shufflevector(t0, t2, 2, 3, 6, 7);
  c2 = __builtin_shufflevector(t1, t3, 0, 1, 4, 5);
  c3 = __builtin_shufflevector(t1, t3, 2, 3, 6, 7);
}
/// The even and the odd lanes of the eight floats a, b.
GEOMR_GF_INLINE V4f evenLanes(const V4f& a, const V4f& b) {
  return __builtin_shufflevector(a, b, 0, 2, 4, 6);
}
GEOMR_GF_INLINE V4f oddLanes(const V4f& a, const V4f& b) {
  return __builtin_shufflevector(a, b, 1, 3, 5, 7);
}
/// Four interleaved 8-bit RGB pixels as three float vectors. Reads 16 bytes for the 12 of the
/// four pixels: the caller keeps 4 bytes readable beyond them.
GEOMR_GF_INLINE void loadRgb4(const unsigned char* rgb, V4f& r, V4f& g, V4f& b) {
  typedef unsigned char V16b __attribute__((vector_size(16)));
  const V16b bytes = loadV<V16b>(rgb);
  r = __builtin_convertvector(__builtin_shufflevector(bytes, bytes, 0, 3, 6, 9), V4f);
  g = __builtin_convertvector(__builtin_shufflevector(bytes, bytes, 1, 4, 7, 10), V4f);
  b = __builtin_convertvector(__builtin_shufflevector(bytes, bytes, 2, 5, 8, 11), V4f);
}

struct Reg4 {
  V4d a;
};
struct Reg6 {
  V4d a;
  V2d b;
};
GEOMR_GF_INLINE Reg4 toReg(const D4& x) { return {loadV<V4d>(&x)}; }
GEOMR_GF_INLINE Reg6 toReg(const D6& x) { return {loadV<V4d>(&x.a), loadV<V2d>(&x.b)}; }
GEOMR_GF_INLINE void store(D4& x, const Reg4& r) { storeV(&x, r.a); }
GEOMR_GF_INLINE void store(D6& x, const Reg6& r) {
  storeV(&x.a, r.a);
  storeV(&x.b, r.b);
}
GEOMR_GF_INLINE void add(Reg4& s, const D4& x) { s.a += loadV<V4d>(&x); }
GEOMR_GF_INLINE void add(Reg6& s, const D6& x) {
  s.a += loadV<V4d>(&x.a);
  s.b += loadV<V2d>(&x.b);
}
GEOMR_GF_INLINE void step(Reg4& s, const D4& plus, const D4& minus) {
  s.a += loadV<V4d>(&plus) - loadV<V4d>(&minus);
}
GEOMR_GF_INLINE void step(Reg6& s, const D6& plus, const D6& minus) {
  s.a += loadV<V4d>(&plus.a) - loadV<V4d>(&minus.a);
  s.b += loadV<V2d>(&plus.b) - loadV<V2d>(&minus.b);
}
GEOMR_GF_INLINE void step(Reg4& s, const Reg4& plus, const D4& minus) {
  s.a += plus.a - loadV<V4d>(&minus);
}
GEOMR_GF_INLINE void step(Reg6& s, const Reg6& plus, const D6& minus) {
  s.a += plus.a - loadV<V4d>(&minus.a);
  s.b += plus.b - loadV<V2d>(&minus.b);
}

// The same in two-double vectors (one SSE2 register each), the register forms of the baseline
// build.
struct Reg4s {
  V2d a0, a1;
};
struct Reg6s {
  V2d a0, a1, b;
};
GEOMR_GF_INLINE Reg4s toReg2(const D4& x) { return {loadV<V2d>(x.v), loadV<V2d>(x.v + 2)}; }
GEOMR_GF_INLINE Reg6s toReg2(const D6& x) {
  return {loadV<V2d>(x.a.v), loadV<V2d>(x.a.v + 2), loadV<V2d>(x.b.v)};
}
GEOMR_GF_INLINE void store(D4& x, const Reg4s& r) {
  storeV(x.v, r.a0);
  storeV(x.v + 2, r.a1);
}
GEOMR_GF_INLINE void store(D6& x, const Reg6s& r) {
  storeV(x.a.v, r.a0);
  storeV(x.a.v + 2, r.a1);
  storeV(x.b.v, r.b);
}
GEOMR_GF_INLINE void add(Reg4s& s, const D4& x) {
  s.a0 += loadV<V2d>(x.v);
  s.a1 += loadV<V2d>(x.v + 2);
}
GEOMR_GF_INLINE void add(Reg6s& s, const D6& x) {
  s.a0 += loadV<V2d>(x.a.v);
  s.a1 += loadV<V2d>(x.a.v + 2);
  s.b += loadV<V2d>(x.b.v);
}
GEOMR_GF_INLINE void step(Reg4s& s, const D4& plus, const D4& minus) {
  s.a0 += loadV<V2d>(plus.v) - loadV<V2d>(minus.v);
  s.a1 += loadV<V2d>(plus.v + 2) - loadV<V2d>(minus.v + 2);
}
GEOMR_GF_INLINE void step(Reg6s& s, const D6& plus, const D6& minus) {
  s.a0 += loadV<V2d>(plus.a.v) - loadV<V2d>(minus.a.v);
  s.a1 += loadV<V2d>(plus.a.v + 2) - loadV<V2d>(minus.a.v + 2);
  s.b += loadV<V2d>(plus.b.v) - loadV<V2d>(minus.b.v);
}
GEOMR_GF_INLINE void step(Reg4s& s, const Reg4s& plus, const D4& minus) {
  s.a0 += plus.a0 - loadV<V2d>(minus.v);
  s.a1 += plus.a1 - loadV<V2d>(minus.v + 2);
}
GEOMR_GF_INLINE void step(Reg6s& s, const Reg6s& plus, const D6& minus) {
  s.a0 += plus.a0 - loadV<V2d>(minus.a.v);
  s.a1 += plus.a1 - loadV<V2d>(minus.a.v + 2);
  s.b += plus.b - loadV<V2d>(minus.b.v);
}
#endif

#ifndef GEOMR_GF_VECTOR
// Without vector types the structs are their own register forms.
GEOMR_GF_INLINE void store(D4& x, const D4& r) { x = r; }
GEOMR_GF_INLINE void store(D6& x, const D6& r) { x = r; }
GEOMR_GF_INLINE void add(D4& s, const D4& x) {
  for (int i = 0; i < 4; ++i) s.v[i] += x.v[i];
}
GEOMR_GF_INLINE void add(D6& s, const D6& x) {
  add(s.a, x.a);
  for (int i = 0; i < 2; ++i) s.b.v[i] += x.b.v[i];
}
/// s += plus - minus.
GEOMR_GF_INLINE void step(D4& s, const D4& plus, const D4& minus) {
  for (int i = 0; i < 4; ++i) s.v[i] += plus.v[i] - minus.v[i];
}
GEOMR_GF_INLINE void step(D6& s, const D6& plus, const D6& minus) {
  step(s.a, plus.a, minus.a);
  for (int i = 0; i < 2; ++i) s.b.v[i] += plus.b.v[i] - minus.b.v[i];
}
#endif

/// The register form of T: four-double vectors when V, else two-double vectors (or T itself
/// without vector types).
template <class T, bool V>
struct RegSelect {
  using type = T;
};
#ifdef GEOMR_GF_VECTOR
template <>
struct RegSelect<D4, true> {
  using type = Reg4;
};
template <>
struct RegSelect<D6, true> {
  using type = Reg6;
};
template <>
struct RegSelect<D4, false> {
  using type = Reg4s;
};
template <>
struct RegSelect<D6, false> {
  using type = Reg6s;
};
#endif
template <class T, bool V>
using RegOf = typename RegSelect<T, V>::type;
template <bool V, class T>
GEOMR_GF_INLINE RegOf<T, V> loadReg(const T& x) {
#ifdef GEOMR_GF_VECTOR
  if constexpr (V) {
    return toReg(x);
  } else {
    return toReg2(x);
  }
#else
  return x;
#endif
}

#if defined(GEOMR_GF_AVX2_DISPATCH) && defined(GEOMR_GF_VECTOR)
#define GEOMR_GF_USE_AVX2 1
bool hasAvx2() {
  static const bool avx2 = cv::checkHardwareSupport(CV_CPU_AVX2);
  return avx2;
}

/// fn(vector forms, args...) compiled for AVX2: flatten inlines fn and all it calls, so the whole
/// kernel is AVX2 code.
template <class Fn, class... Args>
__attribute__((target("avx2"), flatten)) void callAvx2(Fn& fn, Args... args) {
  fn(std::true_type{}, args...);
}
#endif

/// Calls a kernel fn(std::bool_constant<V>, args...): its AVX2 build with the vector forms where
/// the CPU has AVX2 (as OpenCV dispatches its own kernels), else its baseline build with the
/// scalar forms.
template <class Fn, class... Args>
void callBest(Fn& fn, Args... args) {
#ifdef GEOMR_GF_USE_AVX2
  if (hasAvx2()) {
    callAvx2(fn, args...);
    return;
  }
#endif
  fn(std::false_type{}, args...);
}

}  // namespace
}  // namespace geomr::guided_filter_simd
