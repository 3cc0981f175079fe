// Guided image filter of He, Sun and Tang, "Guided Image Filtering", IEEE TPAMI 35(6), 2013,
// Algorithm 1, with every box mean taken over the valid pixels of its window only, and the fast
// guided filter of He and Sun, "Fast Guided Filter", arXiv:1505.00996, 2015 (Algorithm 2).
//
// Notation (TPAMI 2013, Eqs. 7-9 and Algorithm 1): guide I, input p, output q, window w_k of
// radius r around pixel k, regulariser eps:
//   a_k = cov_k(I, p) / (var_k(I) + eps),   b_k = mean_k(p) - a_k mean_k(I)          (Eqs. 7, 8)
//   q_i = mean_i(a) I_i + mean_i(b)                                                  (Eq. 9)
// With a validity weight v (1 valid, 0 not; outside the image counts as invalid) every mean is a
// normalised sum, mean_k(X) = box(v X) / box(v), so invalid depth (0, NaN, masked) takes no part
// and the window is simply truncated at the image border. Without invalid pixels this is the
// standard filter wherever the windows stay inside the image; OpenCV's ximgproc reflects the
// image at the border instead, so the two agree farther than 2r from it.
//
// Implementation: instead of the six box filters and the elementwise passes of Algorithm 1 over
// full-size temporaries, each band of rows streams through two fused sliding boxes, and only the
// output image is allocated. Box 1 keeps running column sums over 2r+1 rows of all channels at
// once, packed per pixel (v, vI, vp, vII | vIp; v, vp, vp^2 when self-guided, I = p), and slides
// a horizontal window over them, so every box sum costs O(1) per pixel whatever r (TPAMI 2013,
// Sec. 3.5); its rows become (d, a_k, b_k) in a ring of 2r+2 rows, d marking where a and b are
// defined. Box 2 slides over those and the output row is written at once (Eq. 9).
// Sums are kept in double: var = E[I^2] - E[I]^2 cancels badly for depth of 1-4 m against
// eps = 1e-4 m^2 (float keeps about 1e-6 of E[I^2] = 16 m^2, 1% of eps), and running float sums
// would also drift over hundreds of updates. The horizontal slide is a serial chain of additions;
// four row segments advance in lockstep to hide its latency, each step adding all channels of a
// pixel at once in SIMD registers. Like OpenCV's own kernels, the band kernel is also compiled
// for AVX2 and picked at run time where the CPU has it. The vector types, loads, transposes and
// that dispatch are in guided_filter_simd.hpp; this file holds the filter.

#include "geomr/conditioning/guided_filter.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>

#include "geomr/core/colour.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "guided_filter_simd.hpp"

namespace geomr {
namespace {

using namespace guided_filter_simd;

constexpr float kMaxFloat = std::numeric_limits<float>::max();

/// A double as the message of an error should show it (std::to_string prints 1e-9 as 0.000000).
std::string numberText(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

// Bits of the per-pixel state kept with a and b.
constexpr int kValid = 1;  ///< the input pixel itself is valid
constexpr int kLone = 2;   ///< valid, and the only valid pixel of its window: keeps its input value

/// One filter call: input p, guide I (the same Mat when self-guided), optional mask.
struct FilterInput {
  const cv::Mat& p;     ///< CV_32FC1
  const cv::Mat& I;     ///< CV_32FC1, same size
  const cv::Mat* mask;  ///< CV_8UC1 or nullptr
  bool self;            ///< I is p: three channels instead of five
};

/// Sanitises row y: v = 1 where valid (finite p and I, and mask != 0, or p > 0 without a mask),
/// else 0, and p, I copied where valid and 0 elsewhere, so that garbage or NaN under an invalid
/// pixel never reaches a sum (0 * NaN is NaN, so weighting by v would not do). I is only written
/// for a separate guide (then it must be given).
template <bool HasMask, bool HasGuide, bool V>
GEOMR_GF_INLINE void sanitise(int W, const float* pr, const float* ir, const uchar* m, float* v,
                              float* I, float* p) {
  int x = 0;
#ifdef GEOMR_GF_VECTOR
  using F = VecF<V>;
  using Iv = VecI<V>;
  constexpr int kLanes = sizeof(F) / sizeof(float);
  const Iv absMask = Iv{} + 0x7fffffff;
  const F one = F{} + 1.f;
  for (; x + kLanes <= W; x += kLanes) {
    const F vp = loadV<F>(pr + x);
    Iv ok;
    if constexpr (HasMask) {
      ok = (__builtin_convertvector(loadV<VecB<V>>(m + x), Iv) != 0) &
           ((F)((Iv)vp & absMask) <= kMaxFloat);
    } else {
      ok = (vp > 0.f) & (vp <= kMaxFloat);  // false for NaN
    }
    if constexpr (HasGuide) {
      const F vi = loadV<F>(ir + x);
      ok &= (F)((Iv)vi & absMask) <= kMaxFloat;
      storeV(I + x, (F)(ok & (Iv)vi));
    }
    storeV(v + x, (F)(ok & (Iv)one));
    storeV(p + x, (F)(ok & (Iv)vp));
  }
#endif
  for (; x < W; ++x) {
    bool ok = HasMask ? (m[x] != 0) & (std::fabs(pr[x]) <= kMaxFloat)
                      : (pr[x] > 0.f) & (pr[x] <= kMaxFloat);
    if constexpr (HasGuide) {
      ok = ok & (std::fabs(ir[x]) <= kMaxFloat);
      I[x] = ok ? ir[x] : 0.f;
    }
    v[x] = ok ? 1.f : 0.f;
    p[x] = ok ? pr[x] : 0.f;
  }
}

template <bool V>
GEOMR_GF_INLINE void sanitiseRow(const FilterInput& in, int y, float* v, float* I, float* p) {
  const int W = in.p.cols;
  const float* pr = in.p.ptr<float>(y);
  const float* ir = in.self ? nullptr : in.I.ptr<float>(y);
  const uchar* m = in.mask ? in.mask->ptr<uchar>(y) : nullptr;
  if (m) {
    ir ? sanitise<true, true, V>(W, pr, ir, m, v, I, p)
       : sanitise<true, false, V>(W, pr, ir, m, v, I, p);
  } else {
    ir ? sanitise<false, true, V>(W, pr, ir, m, v, I, p)
       : sanitise<false, false, V>(W, pr, ir, m, v, I, p);
  }
}

// Per-pixel kernels: scalar forms, then the row loops with their 4-pixel vector forms.

/// Box-1 channels of one pixel from its weight n and I, p. Weighted: n is a block count and I, p
/// block means (the fast filter), so the channels are n-weighted; else n is 0/1 and I = p = 0
/// where n = 0, so the products with n can be left out.
template <bool Weighted>
GEOMR_GF_INLINE D4 packSelf(double n, double p) {
  const double w = Weighted ? n * p : p;
  return D4{{n, w, w * p, 0.0}};
}
template <bool Weighted>
GEOMR_GF_INLINE D6 packGuided(double n, double I, double p) {
  const double wI = Weighted ? n * I : I;
  const double wp = Weighted ? n * p : p;
  return D6{D4{{n, wI, wp, wI * I}}, D2{{wI * p, 0.0}}};
}

/// Eqs. 7, 8 from the window sums n, sI = sum vI, sp, sII, sIp, with one division: with N = n,
/// a = (N sIp - sI sp) / (N sII - sI^2 + N^2 eps) and b = (sp - a sI) / N, both quotients taken
/// from t = 1 / (N (N sII - sI^2 + N^2 eps)). Weights are 0/1 or integer block counts, so a
/// window with any valid weight has n >= 1; elsewhere a and b are undefined (d = 0, a = b = 0).
GEOMR_GF_INLINE D4 coefficients(double n, double sI, double sp, double sII, double sIp,
                                double eps) {
  const bool defined = n > 0.5;
  const double N = defined ? n : 1.0;
  const double v = N * sII - sI * sI;
  const double varN2 = v > 0.0 ? v : 0.0;  // N^2 var(I); rounding can take it below 0
  const double den = varN2 + N * N * eps;
  const double t = 1.0 / (N * den);
  const double a = (N * sIp - sI * sp) * N * t;
  const double b = (sp - a * sI) * (den * t);
  return defined ? D4{{1.0, a, b, 0.0}} : D4{};
}

/// State bits of a pixel from its validity and its window's valid count n.
GEOMR_GF_INLINE int stateBits(int valid, double n) {
  return (valid ? kValid : 0) | (valid && n < 1.5 ? kLone : 0);
}

/// Eq. 9 at a pixel from box 2's sums (count of defined a, b; sum a; sum b).
GEOMR_GF_INLINE float output(const D4& s, float I, float p, int state) {
  const double value = (s.v[1] * I + s.v[2]) / (s.v[0] > 1.0 ? s.v[0] : 1.0);
  return (state & kValid) ? ((state & kLone) ? p : static_cast<float>(value)) : 0.f;
}

/// Packs W pixels of (n, I, p) for box 1 and marks the valid ones.
template <bool Self, bool Weighted, bool V, class T>
GEOMR_GF_INLINE void packRow(int W, const float* n, const float* I, const float* p, T* out,
                             int* valid) {
  int x = 0;
#ifdef GEOMR_GF_VECTOR
  for (; V && x + 4 <= W; x += 4) {
    const V4f fn = loadV<V4f>(n + x);
    storeV(valid + x, (fn > 0.f) & 1);
    const V4d vn = __builtin_convertvector(fn, V4d);
    const V4d vp = __builtin_convertvector(loadV<V4f>(p + x), V4d);
    if constexpr (Self) {
      V4d c0 = vn;
      V4d c1 = Weighted ? vn * vp : vp;
      V4d c2 = c1 * vp;
      V4d c3 = {};
      transpose4(c0, c1, c2, c3);
      storeV(out + x, c0);
      storeV(out + x + 1, c1);
      storeV(out + x + 2, c2);
      storeV(out + x + 3, c3);
    } else {
      const V4d vI = __builtin_convertvector(loadV<V4f>(I + x), V4d);
      V4d c0 = vn;
      V4d c1 = Weighted ? vn * vI : vI;
      V4d c2 = Weighted ? vn * vp : vp;
      const V4d wIp = c1 * vp;
      V4d c3 = c1 * vI;
      transpose4(c0, c1, c2, c3);
      storeV(&out[x].a, c0);
      storeV(&out[x + 1].a, c1);
      storeV(&out[x + 2].a, c2);
      storeV(&out[x + 3].a, c3);
      for (int k = 0; k < 4; ++k) out[x + k].b = D2{{wIp[k], 0.0}};
    }
  }
#endif
  for (; x < W; ++x) {
    if constexpr (Self) {
      out[x] = packSelf<Weighted>(n[x], p[x]);
    } else {
      out[x] = packGuided<Weighted>(n[x], I[x], p[x]);
    }
    valid[x] = n[x] > 0.f;
  }
}

/// a, b (as D4 rows of d, a, b) and the state bits of W pixels from box-1 sums.
template <bool Self, bool V, class T>
GEOMR_GF_INLINE void coefficientRow(int W, const T* s, const int* own, double eps, D4* ab,
                                    int* state) {
  int x = 0;
#ifdef GEOMR_GF_VECTOR
  for (; V && x + 4 <= W; x += 4) {
    V4d n, sI, sp, sII, sIp;
    if constexpr (Self) {
      V4d r0 = loadV<V4d>(s + x), r1 = loadV<V4d>(s + x + 1), r2 = loadV<V4d>(s + x + 2),
          r3 = loadV<V4d>(s + x + 3);
      transpose4(r0, r1, r2, r3);
      n = r0;
      sI = sp = r1;
      sII = sIp = r2;
    } else {
      V4d r0 = loadV<V4d>(&s[x].a), r1 = loadV<V4d>(&s[x + 1].a), r2 = loadV<V4d>(&s[x + 2].a),
          r3 = loadV<V4d>(&s[x + 3].a);
      transpose4(r0, r1, r2, r3);
      n = r0;
      sI = r1;
      sp = r2;
      sII = r3;
      sIp = V4d{s[x].b.v[0], s[x + 1].b.v[0], s[x + 2].b.v[0], s[x + 3].b.v[0]};
    }
    const V4d zero = {}, one = zero + 1.0;
    const V4l defined = n > 0.5;
    const V4d N = selectV(defined, n, one);
    const V4d v = N * sII - sI * sI;
    const V4d varN2 = selectV(v > zero, v, zero);
    const V4d den = varN2 + N * N * eps;
    const V4d t = one / (N * den);
    const V4d a = (N * sIp - sI * sp) * N * t;
    const V4d b = (sp - a * sI) * (den * t);
    V4d c0 = selectV(defined, one, zero);
    V4d c1 = selectV(defined, a, zero);
    V4d c2 = selectV(defined, b, zero);
    V4d c3 = zero;
    transpose4(c0, c1, c2, c3);
    storeV(ab + x, c0);
    storeV(ab + x + 1, c1);
    storeV(ab + x + 2, c2);
    storeV(ab + x + 3, c3);
    // State bits built as doubles, which convert to 32-bit integers in one instruction.
    const V4d valid = __builtin_convertvector(loadV<V4i>(own + x), V4d);
    const V4d lone = selectV(n < 1.5, valid, zero);
    storeV(state + x, __builtin_convertvector(valid * kValid + lone * kLone, V4i));
  }
#endif
  for (; x < W; ++x) {
    if constexpr (Self) {
      ab[x] = coefficients(s[x].v[0], s[x].v[1], s[x].v[1], s[x].v[2], s[x].v[2], eps);
      state[x] = stateBits(own[x], s[x].v[0]);
    } else {
      const D4& q = s[x].a;
      ab[x] = coefficients(q.v[0], q.v[1], q.v[2], q.v[3], s[x].b.v[0], eps);
      state[x] = stateBits(own[x], q.v[0]);
    }
  }
}

/// Eq. 9 over W pixels from box-2 sums.
template <bool V>
GEOMR_GF_INLINE void outputRow(int W, const D4* s, const float* I, const float* p, const int* state,
                               float* q) {
  int x = 0;
#ifdef GEOMR_GF_VECTOR
  for (; V && x + 4 <= W; x += 4) {
    V4d r0 = loadV<V4d>(s + x), r1 = loadV<V4d>(s + x + 1), r2 = loadV<V4d>(s + x + 2),
        r3 = loadV<V4d>(s + x + 3);
    transpose4(r0, r1, r2, r3);
    const V4d one = V4d{} + 1.0;
    const V4d vI = __builtin_convertvector(loadV<V4f>(I + x), V4d);
    const V4d value = (r1 * vI + r2) / selectV(r0 > one, r0, one);
    const V4i st = loadV<V4i>(state + x);
    const V4f filtered =
        selectV((st & kLone) != 0, loadV<V4f>(p + x), __builtin_convertvector(value, V4f));
    storeV(q + x, selectV((st & kValid) != 0, filtered, V4f{}));
  }
#endif
  for (; x < W; ++x) q[x] = output(s[x], I[x], p[x], state[x]);
}

/// A (2r+1)^2 box sliding down an H-row image, truncated at the border, over pixels packed as T.
/// Column sums cover rows [y-r, y+r]; moveTo(y) updates them by one row in and one row out and
/// slides the horizontal window, giving the window sums of row y. Columns are padded with r+1
/// zeros on the left and r on the right so the slide needs no border tests.
template <class T, bool V>
class SlidingBox {
 public:
  /// Memory needed, in elements of T.
  static std::size_t elements(int width, int radius) {
    return 2 * static_cast<std::size_t>(width) + 2 * radius + 1;
  }

  /// Uses `memory` (elements(width, radius) elements) for its column and window sums, and
  /// `zeroRow` (width zeros) for rows outside the image.
  SlidingBox(int width, int height, int radius, T* memory, const T* zeroRow)
      : mW(width),
        mH(height),
        mR(radius),
        mCol(memory),
        mSum(memory + width + 2 * radius + 1),
        mZero(zeroRow) {
    std::fill(mCol, mSum, T{});
  }

  /// Window sums of the current row, x in [0, W).
  const T* sums() const { return mSum; }

  /// Window sums of row y. Rows are visited in increasing order, one apart after the first;
  /// row(yy) gives input row yy (in [0, H)).
  template <class Row>
  GEOMR_GF_INLINE void moveTo(int y, Row&& row) {
    if (mRow < 0) {
      for (int yy = std::max(0, y - mR); yy <= std::min(mH - 1, y + mR); ++yy) {
        updateColumns(row(yy), mZero, 0, mW);
      }
      slide(nullptr, nullptr);
    } else {
      const int yIn = y + mR < mH ? y + mR : -1;
      const int yOut = y - mR - 1 >= 0 ? y - mR - 1 : -1;
      if (yIn >= 0 || yOut >= 0) {
        slide(yIn >= 0 ? row(yIn) : mZero, yOut >= 0 ? row(yOut) : mZero);
      } else {
        slide(nullptr, nullptr);
      }
    }
    mRow = y;
  }

 private:
  T* col() { return mCol + mR + 1; }

  /// col += rowIn - rowOut over columns [x0, x1).
  GEOMR_GF_INLINE void updateColumns(const T* rowIn, const T* rowOut, int x0, int x1) {
    T* c = col();
    for (int x = x0; x < x1; ++x) {
      RegOf<T, V> v = loadReg<V>(c[x]);
      step(v, rowIn[x], rowOut[x]);
      store(c[x], v);
    }
  }

  /// sum(x) = sum(x-1) + col(x+r) - col(x-r-1). The row is cut into four segments, each started
  /// with a direct (2r+1)-term sum, advanced in lockstep: four independent addition chains.
  /// With rowIn/rowOut, the column update (col += rowIn - rowOut) is folded into the slide, each
  /// column updated just before the slide first reads it, which saves a pass over the columns:
  /// the columns around the segment starts first, then column x+r at step x while it lies
  /// before the next segment's start zone, then the rest.
  GEOMR_GF_INLINE void slide(const T* rowIn, const T* rowOut) {
    const int r = mR;
    T* c = col();
    const T* minus = c - r - 1;  // col(x - r - 1) at [x]
    T* out = mSum;
    constexpr int K = 4;
    const int seg = (mW + K - 1) / K;
    int x0[K];
    int len[K];
    int common = seg;
    for (int k = 0; k < K; ++k) {
      x0[k] = std::min(k * seg, mW);
      len[k] = std::min(seg, mW - x0[k]);
      common = std::min(common, len[k]);
    }
    // Folding needs the start zones [x0 - r, x0 + r] apart and a first phase of >= 1 step.
    int fold = 0;  // steps [1, fold) update column x + r of every segment
    if (rowIn) {
      fold = std::min(seg - 2 * r, len[K - 1] - r);
      if (common < 2 || fold < 2) {
        updateColumns(rowIn, rowOut, 0, mW);
        rowIn = nullptr;
        fold = 0;
      } else {
        for (int k = 0; k < K; ++k) {
          updateColumns(rowIn, rowOut, std::max(0, x0[k] - r), std::min(mW, x0[k] + r + 1));
        }
      }
    }
    RegOf<T, V> s[K];
    for (int k = 0; k < K; ++k) {
      s[k] = RegOf<T, V>{};
      if (len[k] <= 0) continue;
      for (int j = -r; j <= r; ++j) add(s[k], c[x0[k] + j]);
      store(out[x0[k]], s[k]);
    }
    RegOf<T, V> s0 = s[0], s1 = s[1], s2 = s[2], s3 = s[3];
    const int a0 = x0[0], a1 = x0[1], a2 = x0[2], a3 = x0[3];
    auto foldStep = [&](RegOf<T, V>& sk, int x) {
      RegOf<T, V> v = loadReg<V>(c[x + r]);
      step(v, rowIn[x + r], rowOut[x + r]);
      store(c[x + r], v);
      step(sk, v, minus[x]);
    };
    for (int i = 1; i < fold; ++i) {
      foldStep(s0, a0 + i);
      store(out[a0 + i], s0);
      foldStep(s1, a1 + i);
      store(out[a1 + i], s1);
      foldStep(s2, a2 + i);
      store(out[a2 + i], s2);
      foldStep(s3, a3 + i);
      store(out[a3 + i], s3);
    }
    if (rowIn) {
      // Columns neither in a start zone nor reached by the folded steps.
      for (int k = 0; k < K; ++k) {
        const int end = k + 1 < K ? x0[k + 1] - r : mW;
        updateColumns(rowIn, rowOut, x0[k] + r + fold, end);
      }
    }
    const T* plus = c + r;  // col(x + r) at [x]
    for (int i = std::max(fold, 1); i < common; ++i) {
      step(s0, plus[a0 + i], minus[a0 + i]);
      store(out[a0 + i], s0);
      step(s1, plus[a1 + i], minus[a1 + i]);
      store(out[a1 + i], s1);
      step(s2, plus[a2 + i], minus[a2 + i]);
      store(out[a2 + i], s2);
      step(s3, plus[a3 + i], minus[a3 + i]);
      store(out[a3 + i], s3);
    }
    s[0] = s0;
    s[1] = s1;
    s[2] = s2;
    s[3] = s3;
    for (int k = 0; k < K; ++k) {
      for (int i = std::max(common, 1); i < len[k]; ++i) {
        step(s[k], plus[x0[k] + i], minus[x0[k] + i]);
        store(out[x0[k] + i], s[k]);
      }
    }
  }

  int mW;
  int mH;
  int mR;
  int mRow = -1;
  T* mCol;
  T* mSum;
  const T* mZero;
};

/// Rows of an image kept in a ring of the last `rows` rows (row y in slot y mod rows).
template <class T>
class RowRing {
 public:
  RowRing(int width, int rows, T* memory) : mW(width), mRows(rows), mData(memory) {}
  T* row(int y) { return mData + static_cast<std::size_t>(y % mRows) * mW; }

 private:
  int mW;
  int mRows;
  T* mData;
};

/// Scratch memory of the calling thread, reused from call to call. A band's rings take about
/// 1 MB for a VGA frame, and memory fresh from the system costs a page fault per 4 KB on every
/// call (0.1-0.3 ms per frame measured, far more on a virtual machine), so it stays with the
/// thread, up to kKeepBytes. Each slot holds one arena per thread at a time (a nested arena of
/// the same slot gets its own memory): kBands for the band kernels, kGuide for the float guide
/// of one guidedFilter() call, kLowRes for the low-resolution images of the fast filter.
class ScratchArena {
 public:
  static constexpr std::size_t kKeepBytes = std::size_t(32) << 20;
  static constexpr std::size_t kAlign = 64;
  enum Slot { kBands = 0, kGuide = 1, kLowRes = 2 };

  explicit ScratchArena(std::size_t bytes, Slot slot = kBands) {
    Buffer& b = buffer(slot);
    if (b.inUse || bytes > kKeepBytes) {
      mOwn.reset(new unsigned char[bytes + kAlign]);
      mBase = mOwn.get();
    } else {
      if (b.size < bytes) {
        b.data.reset();  // release before allocating the larger buffer
        b.data.reset(new unsigned char[bytes + kAlign]);
        b.size = bytes;
      }
      b.inUse = true;
      mShared = &b;
      mBase = b.data.get();
    }
    mNext = (reinterpret_cast<std::uintptr_t>(mBase) + kAlign - 1) & ~(kAlign - 1);
  }
  ~ScratchArena() {
    if (mShared) mShared->inUse = false;
  }
  ScratchArena(const ScratchArena&) = delete;
  ScratchArena& operator=(const ScratchArena&) = delete;

  /// Bytes to ask for `count` elements of T (with the alignment padding).
  template <class T>
  static std::size_t bytes(std::size_t count) {
    return (count * sizeof(T) + kAlign - 1) & ~(kAlign - 1);
  }
  /// `count` uninitialised elements of T (trivial types only).
  template <class T>
  T* take(std::size_t count) {
    static_assert(std::is_trivially_copyable_v<T>, "scratch holds plain data only");
    T* p = reinterpret_cast<T*>(mNext);
    mNext += bytes<T>(count);
    return p;
  }

 private:
  struct Buffer {
    std::unique_ptr<unsigned char[]> data;
    std::size_t size = 0;
    bool inUse = false;
  };
  static Buffer& buffer(Slot slot) {
    thread_local Buffer b[3];
    return b[slot];
  }

  std::unique_ptr<unsigned char[]> mOwn;
  Buffer* mShared = nullptr;
  unsigned char* mBase = nullptr;
  std::uintptr_t mNext = 0;
};

/// Both boxes of the filter over output rows [y0, y1) of a W x H image (TPAMI 2013, Algorithm 1).
/// load(vec, y, T* packed, int* valid) gives row y packed for box 1 (packRow) and the validity
/// (0/1) of its pixels; emit(vec, y, const D4* sums, const int* state) gets box 2's window sums
/// (count of defined a, b; sum of a; sum of b) and the state bits of row y; vec is
/// std::bool_constant<V>, so that they use the same forms. Box 1 runs r rows beyond the band on
/// each side, so bands are independent. The rings and boxes live in the thread's scratch memory.
template <bool Self, bool V, class Load, class Emit>
GEOMR_GF_INLINE void filterBandBody(int W, int H, int r, double eps, int y0, int y1, Load& load,
                                    Emit& emit) {
  using T = std::conditional_t<Self, D4, D6>;
  // eps below 1e-30 changes no a_k in double but could overflow t = 1 / (N^3 eps) where var = 0.
  eps = std::max(eps, 1e-30);
  const int ringRows = std::min(2 * r + 2, H);
  const std::size_t ring = static_cast<std::size_t>(W) * ringRows;
  const std::size_t box1Size = SlidingBox<T, V>::elements(W, r);
  const std::size_t box2Size = SlidingBox<D4, V>::elements(W, r);
  ScratchArena arena(ScratchArena::bytes<T>(ring) + 2 * ScratchArena::bytes<int>(ring) +
                     ScratchArena::bytes<D4>(ring) + ScratchArena::bytes<T>(W) +
                     ScratchArena::bytes<D4>(W) + ScratchArena::bytes<T>(box1Size) +
                     ScratchArena::bytes<D4>(box2Size));
  RowRing<T> inRing(W, ringRows, arena.take<T>(ring));
  RowRing<int> validRing(W, ringRows, arena.take<int>(ring));
  RowRing<D4> abRing(W, ringRows, arena.take<D4>(ring));
  RowRing<int> stateRing(W, ringRows, arena.take<int>(ring));
  T* zeroT = arena.take<T>(W);
  D4* zeroD4 = arena.take<D4>(W);
  std::fill(zeroT, zeroT + W, T{});
  std::fill(zeroD4, zeroD4 + W, D4{});

  // Box 1 starts at row max(0, y0 - r), whose window starts r rows higher.
  int loaded = std::max(0, y0 - 2 * r) - 1;  // last input row in the ring
  auto row1 = [&](int y) -> const T* {
    while (loaded < y) {
      ++loaded;
      load(std::bool_constant<V>{}, loaded, inRing.row(loaded), validRing.row(loaded));
    }
    return inRing.row(y);
  };
  SlidingBox<T, V> box1(W, H, r, arena.take<T>(box1Size), zeroT);

  // Rows of (d, a, b) (Eqs. 7, 8) from box 1, produced ahead of box 2.
  int produced = std::max(0, y0 - r) - 1;
  auto produceAB = [&](int y) {
    box1.moveTo(y, row1);
    coefficientRow<Self, V>(W, box1.sums(), validRing.row(y), eps, abRing.row(y), stateRing.row(y));
  };

  SlidingBox<D4, V> box2(W, H, r, arena.take<D4>(box2Size), zeroD4);
  auto row2 = [&](int y) -> const D4* { return abRing.row(y); };

  for (int y = y0; y < y1; ++y) {
    while (produced < std::min(H - 1, y + r)) produceAB(++produced);
    box2.moveTo(y, row2);
    emit(std::bool_constant<V>{}, y, box2.sums(), stateRing.row(y));
  }
}

/// filterBandBody through callBest: the AVX2 or the baseline build of the band kernel.
template <bool Self, class Load, class Emit>
void filterBand(int W, int H, int r, double eps, int y0, int y1, Load& load, Emit& emit) {
  auto body = [&](auto vec, int b0, int b1) GEOMR_GF_LAMBDA_INLINE {
    filterBandBody<Self, decltype(vec)::value>(W, H, r, eps, b0, b1, load, emit);
  };
  callBest(body, y0, y1);
}

/// Calls fn(y0, y1) over row bands of an H-row image, one band per OpenCV thread. Each band
/// recomputes box 1 over 2r extra rows, so bands are kept at least 4r + 2 rows tall.
template <class Fn>
void forEachBand(int H, int r, Fn&& fn) {
  const int threads = cv::getNumThreads();
  const int bands = threads <= 1 ? 1 : std::max(1, std::min(threads, H / (4 * r + 2)));
  if (bands == 1) {
    fn(0, H);
    return;
  }
  cv::parallel_for_(cv::Range(0, bands), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) fn(i * H / bands, (i + 1) * H / bands);
  });
}

/// Calls the kernel fn(vec, range) (through callBest) over [0, rows) in one stripe per OpenCV
/// thread: each stripe sets up row buffers and a cache of upsampled rows, so many small stripes
/// would cost more than they share.
template <class Fn>
void forEachStripe(int rows, Fn&& fn) {
  const int threads = std::max(1, std::min(cv::getNumThreads(), rows));
  if (threads == 1) {
    callBest(fn, cv::Range(0, rows));
    return;
  }
  cv::parallel_for_(
      cv::Range(0, rows), [&](const cv::Range& range) { callBest(fn, range); }, threads);
}

/// Radius actually used: beyond max(W, H) every window already covers the whole image.
int effectiveRadius(int radius, const cv::Size& size) {
  return std::min(radius, std::max(size.width, size.height));
}

/// The exact filter (TPAMI 2013, Algorithm 1) with validity-normalised box means.
cv::Mat exactFilter(const FilterInput& in, const GuidedFilterOptions& options) {
  const int W = in.p.cols;
  const int H = in.p.rows;
  const int r = effectiveRadius(options.radius, in.p.size());
  cv::Mat q(H, W, CV_32FC1);
  auto emit = [&](auto vec, int y, const D4* sums, const int* state) GEOMR_GF_LAMBDA_INLINE {
    outputRow<decltype(vec)::value>(W, sums, in.I.ptr<float>(y), in.p.ptr<float>(y), state,
                                    q.ptr<float>(y));
  };
  forEachBand(H, r, [&](int y0, int y1) {
    std::vector<float> buf(3 * static_cast<std::size_t>(W));
    float* v = buf.data();
    float* I = v + W;
    float* p = I + W;
    if (in.self) {
      auto load = [&](auto vec, int y, D4* packed, int* valid) GEOMR_GF_LAMBDA_INLINE {
        sanitiseRow<decltype(vec)::value>(in, y, v, nullptr, p);
        packRow<true, false, decltype(vec)::value>(W, v, nullptr, p, packed, valid);
      };
      filterBand<true>(W, H, r, options.eps, y0, y1, load, emit);
    } else {
      auto load = [&](auto vec, int y, D6* packed, int* valid) GEOMR_GF_LAMBDA_INLINE {
        sanitiseRow<decltype(vec)::value>(in, y, v, I, p);
        packRow<false, false, decltype(vec)::value>(W, v, I, p, packed, valid);
      };
      filterBand<false>(W, H, r, options.eps, y0, y1, load, emit);
    }
  });
  return q;
}

/// acc[x] += row[x] for x < W.
template <bool V>
GEOMR_GF_INLINE void accumulateRow(float* acc, const float* row, int W) {
  int x = 0;
#ifdef GEOMR_GF_VECTOR
  using F = VecF<V>;
  constexpr int kLanes = sizeof(F) / sizeof(float);
  for (; x + kLanes <= W; x += kLanes) storeV(acc + x, loadV<F>(acc + x) + loadV<F>(row + x));
#endif
  for (; x < W; ++x) acc[x] += row[x];
}

/// out[X] = sum of in[] over block X = [X s, X s + s) (the last block may be shorter), X < Wl.
template <bool V>
GEOMR_GF_INLINE void blockSums(const float* in, int W, int s, float* out) {
  const int Wl = (W + s - 1) / s;
  int X = 0;
#ifdef GEOMR_GF_VECTOR
  if (s == 4) {
    for (; 4 * (X + 4) <= W; X += 4) {
      V4f c0 = loadV<V4f>(in + 4 * X), c1 = loadV<V4f>(in + 4 * X + 4),
          c2 = loadV<V4f>(in + 4 * X + 8), c3 = loadV<V4f>(in + 4 * X + 12);
      transpose4(c0, c1, c2, c3);  // c0..c3: the first..last value of blocks X..X+3
      storeV(out + X, ((c0 + c1) + c2) + c3);
    }
  } else if (s == 2) {
    for (; 2 * (X + 4) <= W; X += 4) {
      const V4f c0 = loadV<V4f>(in + 2 * X), c1 = loadV<V4f>(in + 2 * X + 4);
      storeV(out + X, evenLanes(c0, c1) + oddLanes(c0, c1));
    }
  }
#endif
  for (; X < Wl; ++X) {
    float sum = 0.f;
    for (int x = X * s; x < std::min(W, X * s + s); ++x) sum += in[x];
    out[X] = sum;
  }
}

/// Linear interpolation of one row of Wl low-resolution values m to W = about Wl s pixels, with
/// pixel centres aligned (low-resolution X sits at X s + (s - 1) / 2, as for cv::resize
/// INTER_LINEAR) and the first and last values held beyond the outer centres. The pixels
/// between centres i and i + 1 form a run of s starting at i s + start, with the same weights
/// t[0..s) in every run, so no per-pixel index arithmetic is needed.
class RowUpsampler {
 public:
  RowUpsampler(int Wl, int W, int s) : mWl(Wl), mW(W), mS(s), mStart(s / 2), mT(s) {
    for (int j = 0; j < s; ++j) mT[j] = static_cast<float>((mStart + j + 0.5) / s - 0.5);
  }

  template <bool V>
  GEOMR_GF_INLINE void run(const float* m, float* out) const {
    const int s = mS;
    const int head = std::min(mStart, mW);
    std::fill(out, out + head, m[0]);
    for (int i = 0; i + 1 < mWl; ++i) {
      const int x0 = i * s + mStart;
      const float m0 = m[i];
      const float d = m[i + 1] - m[i];
      int j = 0;
#ifdef GEOMR_GF_VECTOR
      for (; j + 4 <= s && x0 + j + 4 <= mW; j += 4) {
        storeV(out + x0 + j, m0 + loadV<V4f>(mT.data() + j) * d);
      }
#endif
      for (; j < s && x0 + j < mW; ++j) out[x0 + j] = m0 + mT[j] * d;
    }
    const int tail = std::max(head, std::min(mW, (mWl - 1) * s + mStart));
    std::fill(out + tail, out + mW, m[mWl - 1]);
  }

 private:
  int mWl;
  int mW;
  int mS;
  int mStart;  ///< first pixel right of centre 0: ceil((s - 1) / 2) = s / 2
  std::vector<float> mT;
};

/// The fast guided filter (He and Sun 2015, Algorithm 2) with the validity weights: p and I are
/// reduced to s x s blocks as means over the block's valid pixels (so invalid pixels do not leak
/// into a block's value), weighted by the block's valid count, which makes the low-resolution
/// sums of v, vI, vp exactly the full-resolution sums over the same blocks; a and b and their
/// means are computed at that resolution with radius r/s, mean(a) and mean(b) are upsampled
/// bilinearly and q = mean(a) I + mean(b) with the full-resolution guide (Eq. 9).
cv::Mat fastFilter(const FilterInput& in, const GuidedFilterOptions& options) {
  const int s = options.subsample;
  const int W = in.p.cols;
  const int H = in.p.rows;
  const int Wl = (W + s - 1) / s;
  const int Hl = (H + s - 1) / s;
  const int rl = effectiveRadius(options.radius / s, cv::Size(Wl, Hl));

  // Block reduction: valid count, and the valid means of p and I.
  const std::size_t lowCount = static_cast<std::size_t>(Wl) * Hl;
  ScratchArena arena(5 * ScratchArena::bytes<float>(lowCount), ScratchArena::kLowRes);
  cv::Mat nl(Hl, Wl, CV_32FC1, arena.take<float>(lowCount));
  cv::Mat pl(Hl, Wl, CV_32FC1, arena.take<float>(lowCount));
  cv::Mat il = in.self ? pl : cv::Mat(Hl, Wl, CV_32FC1, arena.take<float>(lowCount));
  forEachStripe(Hl, [&](auto vec, const cv::Range& range) GEOMR_GF_LAMBDA_INLINE {
    constexpr bool V = decltype(vec)::value;
    std::vector<float> buf(6 * static_cast<std::size_t>(W) + 2 * static_cast<std::size_t>(Wl));
    float* v = buf.data();
    float* I = v + W;
    float* p = I + W;
    float* accN = p + W;
    float* accI = accN + W;
    float* accP = accI + W;
    float* sumI = accP + W;
    float* sumP = sumI + Wl;
    for (int Y = range.start; Y < range.end; ++Y) {
      std::fill(accN, accN + 3 * W, 0.f);
      for (int y = Y * s; y < std::min(H, Y * s + s); ++y) {
        sanitiseRow<V>(in, y, v, I, p);
        accumulateRow<V>(accN, v, W);
        accumulateRow<V>(accP, p, W);
        if (!in.self) accumulateRow<V>(accI, I, W);
      }
      float* nr = nl.ptr<float>(Y);
      float* pr = pl.ptr<float>(Y);
      float* ir = il.ptr<float>(Y);
      blockSums<V>(accN, W, s, nr);
      blockSums<V>(accP, W, s, sumP);
      if (!in.self) blockSums<V>(accI, W, s, sumI);
      for (int X = 0; X < Wl; ++X) {
        const float inv = nr[X] > 0.f ? 1.f / nr[X] : 0.f;
        pr[X] = sumP[X] * inv;
        if (!in.self) ir[X] = sumI[X] * inv;
      }
    }
  });

  cv::Mat meanA(Hl, Wl, CV_32FC1, arena.take<float>(lowCount));
  cv::Mat meanB(Hl, Wl, CV_32FC1, arena.take<float>(lowCount));
  auto emit = [&](auto, int y, const D4* sums, const int*) GEOMR_GF_LAMBDA_INLINE {
    float* ma = meanA.ptr<float>(y);
    float* mb = meanB.ptr<float>(y);
    for (int x = 0; x < Wl; ++x) {
      const double inv = 1.0 / std::max(sums[x].v[0], 1.0);  // sums are 0 where undefined
      ma[x] = static_cast<float>(sums[x].v[1] * inv);
      mb[x] = static_cast<float>(sums[x].v[2] * inv);
    }
  };
  forEachBand(Hl, rl, [&](int y0, int y1) {
    if (in.self) {
      auto load = [&](auto vec, int y, D4* packed, int* valid) GEOMR_GF_LAMBDA_INLINE {
        packRow<true, true, decltype(vec)::value>(Wl, nl.ptr<float>(y), nullptr, pl.ptr<float>(y),
                                                  packed, valid);
      };
      filterBand<true>(Wl, Hl, rl, options.eps, y0, y1, load, emit);
    } else {
      auto load = [&](auto vec, int y, D6* packed, int* valid) GEOMR_GF_LAMBDA_INLINE {
        packRow<false, true, decltype(vec)::value>(Wl, nl.ptr<float>(y), il.ptr<float>(y),
                                                   pl.ptr<float>(y), packed, valid);
      };
      filterBand<false>(Wl, Hl, rl, options.eps, y0, y1, load, emit);
    }
  });

  // Bilinear upsampling of mean(a) and mean(b). The 2x2 neighbours of a valid pixel's block lie
  // within one low-resolution pixel of it, inside every neighbour's r/s >= 1 window, so their
  // mean(a) and mean(b) are always defined. Low-resolution rows are upsampled horizontally on
  // demand and the last two kept; each output row is then a vertical blend of two of them.
  const RowUpsampler upsample(Wl, W, s);
  cv::Mat q(H, W, CV_32FC1);
  forEachStripe(H, [&](auto vec, const cv::Range& range) GEOMR_GF_LAMBDA_INLINE {
    constexpr bool V = decltype(vec)::value;
    std::vector<float> buf(7 * static_cast<std::size_t>(W));
    float* up[2][2] = {{buf.data(), buf.data() + W}, {buf.data() + 2 * W, buf.data() + 3 * W}};
    int upRow[2] = {-1, -1};
    float* p = buf.data() + 4 * W;
    float* guideRow = buf.data() + 5 * W;
    float* v = buf.data() + 6 * W;
    auto upsampled = [&](int Y) -> float* const* {
      for (int k = 0; k < 2; ++k) {
        if (upRow[k] == Y) return up[k];
      }
      const int k = upRow[0] == Y - 1 ? 1 : 0;  // keep the row above, replace the other
      upsample.run<V>(meanA.ptr<float>(Y), up[k][0]);
      upsample.run<V>(meanB.ptr<float>(Y), up[k][1]);
      upRow[k] = Y;
      return up[k];
    };
    for (int y = range.start; y < range.end; ++y) {
      const double f = (y + 0.5) / s - 0.5;
      const int i = static_cast<int>(std::floor(f));
      const float t = static_cast<float>(f - i);
      float* const* lo = upsampled(std::clamp(i, 0, Hl - 1));
      float* const* hi = upsampled(std::clamp(i + 1, 0, Hl - 1));
      const float* a0 = lo[0];
      const float* b0 = lo[1];
      const float* a1 = hi[0];
      const float* b1 = hi[1];
      sanitiseRow<V>(in, y, v, guideRow, p);
      const float* I = in.I.ptr<float>(y);
      float* qr = q.ptr<float>(y);
      int x = 0;
#ifdef GEOMR_GF_VECTOR
      using F = VecF<V>;
      constexpr int kLanes = sizeof(F) / sizeof(float);
      for (; x + kLanes <= W; x += kLanes) {
        const F va0 = loadV<F>(a0 + x), vb0 = loadV<F>(b0 + x);
        const F ma = va0 + t * (loadV<F>(a1 + x) - va0);
        const F mb = vb0 + t * (loadV<F>(b1 + x) - vb0);
        storeV(qr + x, selectV(loadV<F>(v + x) > 0.f, ma * loadV<F>(I + x) + mb, F{}));
      }
#endif
      for (; x < W; ++x) {
        const float ma = a0[x] + t * (a1[x] - a0[x]);
        const float mb = b0[x] + t * (b1[x] - b0[x]);
        qr[x] = v[x] > 0.f ? ma * I[x] + mb : 0.f;  // Eq. 9 at full resolution
      }
    }
  });
  return q;
}

cv::Mat runFilter(const FilterInput& in, const GuidedFilterOptions& options) {
  return options.subsample == 1 ? exactFilter(in, options) : fastFilter(in, options);
}

/// The guide as CV_32FC1. Colour (CV_8UC3, RGB order as GeoMR's sources deliver it) becomes the
/// Rec. 601 luma (kLuma601: 0.299 R + 0.587 G + 0.114 B) / 255, as OpenCV's RGB2GRAY, grey CV_8UC1
/// becomes g / 255, both in [0, 1] and kept in float (no rounding back to 8 bits). A CV_32FC1 guide
/// is used as it is. With `scratch` (one call of the free function) a converted guide lives in the
/// thread's scratch memory, else (the GuidedFilter object outlives the caller's Mat) in its own
/// copy.
cv::Mat floatGuide(const cv::Mat& guide, std::unique_ptr<ScratchArena>* scratch, const char* who) {
  const int type = guide.type();
  if (guide.empty() || (type != CV_32FC1 && type != CV_8UC1 && type != CV_8UC3)) {
    throw PreconditionError(std::string(who) +
                            ": the guide must be CV_32FC1, CV_8UC1 or CV_8UC3, got " +
                            describeImage(guide));
  }
  if (type == CV_32FC1) return scratch ? guide : guide.clone();
  cv::Mat out;
  if (scratch) {
    const std::size_t count = guide.total();
    *scratch =
        std::make_unique<ScratchArena>(ScratchArena::bytes<float>(count), ScratchArena::kGuide);
    out = cv::Mat(guide.size(), CV_32FC1, (*scratch)->take<float>(count));
  } else {
    out.create(guide.size(), CV_32FC1);
  }
  if (type == CV_8UC1) {
    guide.convertTo(out, CV_32F, 1.0 / 255.0);
  } else {
    constexpr float kR = kLuma601[0] / 255.f, kG = kLuma601[1] / 255.f, kB = kLuma601[2] / 255.f;
    const int W = guide.cols;
    forEachStripe(guide.rows, [&](auto vec, const cv::Range& range) GEOMR_GF_LAMBDA_INLINE {
      [[maybe_unused]] constexpr bool V = decltype(vec)::value;
      for (int y = range.start; y < range.end; ++y) {
        const uchar* c = guide.ptr<uchar>(y);
        float* g = out.ptr<float>(y);
        int x = 0;
#ifdef GEOMR_GF_VECTOR
        for (; V && 3 * x + 16 <= 3 * W; x += 4) {  // 16 bytes read for the 12 of four pixels
          V4f r, gr, b;
          loadRgb4(c + 3 * x, r, gr, b);
          storeV(g + x, kR * r + kG * gr + kB * b);
        }
#endif
        for (; x < W; ++x) g[x] = kR * c[3 * x] + kG * c[3 * x + 1] + kB * c[3 * x + 2];
      }
    });
  }
  return out;
}

/// Checks the input (and mask) of a filter call against the guide size.
void checkInput(const cv::Mat& input, const cv::Size& guideSize, const cv::Mat& validMask,
                const char* who) {
  requireImage(input, CV_32FC1, guideSize, who, "the input (of the guide's size)");
  requireOptionalImage(validMask, CV_8UC1, input.size(), who, "validMask");
}

/// True when two CV_32FC1 images of the same size hold the same bits (the input is its own guide).
bool sameImage(const cv::Mat& x, const cv::Mat& y) {
  if (x.size() != y.size() || x.type() != y.type()) return false;
  if (x.data == y.data && x.step == y.step) return true;
  const std::size_t bytes = x.elemSize() * x.cols;
  for (int r = 0; r < x.rows; ++r) {
    if (std::memcmp(x.ptr(r), y.ptr(r), bytes) != 0) return false;
  }
  return true;
}

}  // namespace

void GuidedFilterOptions::validate() const {
  if (radius < 1) {
    throw PreconditionError("GuidedFilterOptions: radius must be >= 1, got " +
                            std::to_string(radius));
  }
  if (!(eps > 0.0) || !std::isfinite(eps)) {
    throw PreconditionError("GuidedFilterOptions: eps must be positive and finite, got " +
                            numberText(eps));
  }
  if (subsample < 1) {
    throw PreconditionError("GuidedFilterOptions: subsample must be >= 1, got " +
                            std::to_string(subsample));
  }
  if (radius / subsample < 1) {
    throw PreconditionError("GuidedFilterOptions: radius / subsample must be >= 1, got radius " +
                            std::to_string(radius) + " with subsample " +
                            std::to_string(subsample));
  }
}

struct GuidedFilter::Impl {
  GuidedFilterOptions mOptions;
  cv::Mat mGuide;               ///< CV_32FC1
  bool mGuideWasFloat = false;  ///< given as CV_32FC1: an identical input is self-guided
};

GuidedFilter::GuidedFilter(const cv::Mat& guide, const GuidedFilterOptions& options)
    : mImpl(std::make_unique<Impl>()) {
  options.validate();
  mImpl->mOptions = options;
  // All box statistics are weighted by the input's validity, which is only known per input, so
  // the guide-only work that can be done here is its conversion to float.
  mImpl->mGuide = floatGuide(guide, nullptr, "GuidedFilter");
  mImpl->mGuideWasFloat = guide.type() == CV_32FC1;
}

GuidedFilter::~GuidedFilter() = default;
GuidedFilter::GuidedFilter(GuidedFilter&&) noexcept = default;
GuidedFilter& GuidedFilter::operator=(GuidedFilter&&) noexcept = default;

cv::Mat GuidedFilter::filter(const cv::Mat& input, const cv::Mat& validMask) const {
  if (!mImpl) throw PreconditionError("GuidedFilter::filter: the filter was moved from");
  checkInput(input, mImpl->mGuide.size(), validMask, "GuidedFilter::filter");
  // Self-guided depth (the same image as guide and input) needs 3 box channels instead of 5 and
  // gives the same result, so detect it.
  const bool self = mImpl->mGuideWasFloat && sameImage(input, mImpl->mGuide);
  const FilterInput in{input, self ? input : mImpl->mGuide,
                       validMask.empty() ? nullptr : &validMask, self};
  return runFilter(in, mImpl->mOptions);
}

cv::Mat guidedFilter(const cv::Mat& input, const cv::Mat& guide, const GuidedFilterOptions& options,
                     const cv::Mat& validMask) {
  options.validate();
  const char* who = "guidedFilter";
  const cv::Mat* mask = validMask.empty() ? nullptr : &validMask;
  if (guide.empty()) {
    checkInput(input, input.size(), validMask, who);
    return runFilter(FilterInput{input, input, mask, true}, options);
  }
  std::unique_ptr<ScratchArena> scratch;  // holds a converted guide until the call returns
  const cv::Mat I = floatGuide(guide, &scratch, who);
  checkInput(input, I.size(), validMask, who);
  const bool self = guide.type() == CV_32FC1 && sameImage(input, I);
  return runFilter(FilterInput{input, self ? input : I, mask, self}, options);
}

}  // namespace geomr
