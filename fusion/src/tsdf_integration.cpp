#include "tsdf_integration.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <utility>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <Eigen/Geometry>
#include <opencv2/core/utility.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/stopwatch.hpp"

namespace geomr::tsdf {

namespace {

/// Weight of an observation at a grazing angle or without a neighbour to estimate its angle.
constexpr float kMinObservationWeight = 0.05f;

// --- lanes --------------------------------------------------------------------------------------
// The per-pixel and per-voxel stages (block finding, observation weights, voxel update) run on
// several lanes at a time in the vector types of GCC and Clang: four lanes (SSE2 on x86-64, NEON
// on ARM) and, on x86-64 CPUs with AVX2, eight (callBest()). Every lane computes, masks select; a
// comparison gives all-ones (true) or zero lanes. Each helper does what its scalar namesake does
// lane by lane, with the same operations in the same order (no fused multiply-add), so both
// builds compute what a scalar loop would: the same volume on every CPU.
#if !defined(__GNUC__)
#error "tsdf_integration.cpp needs the vector extensions of GCC (12 or later) or Clang"
#endif
// The kernels are small inline pieces that must end up in one function, where the frame's
// constants stay in registers (and, in the AVX2 build, which is AVX2 code throughout).
#define GEOMR_TSDF_INLINE inline __attribute__((always_inline))
#if defined(__x86_64__)
#define GEOMR_TSDF_AVX2 1
// Returning 32-byte vectors differs between SSE2 and AVX code; the 8-lane helpers are inlined
// into AVX2 code, so no call crosses that boundary.
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

using F4 = float __attribute__((vector_size(16)));
using I4 = std::int32_t __attribute__((vector_size(16)));
using F8 = float __attribute__((vector_size(32)));
using I8 = std::int32_t __attribute__((vector_size(32)));
template <class F>
struct LaneTypes;
template <>
struct LaneTypes<F4> {
  using Int = I4;
};
template <>
struct LaneTypes<F8> {
  using Int = I8;
};
template <class F>
using IntOf = typename LaneTypes<F>::Int;
template <class V>
constexpr int kWidth = int(sizeof(V) / sizeof(float));
constexpr int kMaxLanes = kWidth<F8>;

template <class V, class T>
GEOMR_TSDF_INLINE V splat(T x) {
  return V{} + x;
}
template <class V, int... K>
GEOMR_TSDF_INLINE V laneIndex(std::integer_sequence<int, K...>) {
  return V{K...};
}
/// (0, 1, 2, ...)
template <class V>
GEOMR_TSDF_INLINE V laneIndex() {
  return laneIndex<V>(std::make_integer_sequence<int, kWidth<V>>());
}
template <class V>
GEOMR_TSDF_INLINE V load(const void* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class V>
GEOMR_TSDF_INLINE void store(void* p, const V& v) {
  std::memcpy(p, &v, sizeof v);
}
template <class V, class M>
GEOMR_TSDF_INLINE V select(const M& mask, const V& a, const V& b) {
  return mask ? a : b;
}
template <class F>
GEOMR_TSDF_INLINE F vmin(const F& a, const F& b) {  // std::min
  return select(b < a, b, a);
}
template <class F>
GEOMR_TSDF_INLINE F vmax(const F& a, const F& b) {  // std::max
  return select(a < b, b, a);
}
template <class F>
GEOMR_TSDF_INLINE F vabs(const F& a) {
  return F(IntOf<F>(a) & 0x7fffffff);
}
template <class F>
GEOMR_TSDF_INLINE IntOf<F> truncToInt(const F& a) {  // int(x)
  return __builtin_convertvector(a, IntOf<F>);
}
GEOMR_TSDF_INLINE F4 toFloat(const I4& a) { return __builtin_convertvector(a, F4); }
GEOMR_TSDF_INLINE F8 toFloat(const I8& a) { return __builtin_convertvector(a, F8); }
template <class F, class I, int... K>
GEOMR_TSDF_INLINE F gather(const float* p, const I& index, std::integer_sequence<int, K...>) {
  return F{p[index[K]]...};
}
/// (p[index[0]], p[index[1]], ...): scalar loads.
template <class I>
GEOMR_TSDF_INLINE auto gather(const float* p, const I& index) {
  using F = decltype(toFloat(index));
  return gather<F>(p, index, std::make_integer_sequence<int, kWidth<F>>());
}
GEOMR_TSDF_INLINE F4 vsqrt(const F4& a) {
#if defined(__SSE2__)
  return F4(_mm_sqrt_ps(__m128(a)));
#else
  return F4{std::sqrt(a[0]), std::sqrt(a[1]), std::sqrt(a[2]), std::sqrt(a[3])};
#endif
}
/// Bit k set where lane k of `mask` is true.
GEOMR_TSDF_INLINE unsigned laneBits(const I4& mask) {
#if defined(__SSE2__)
  return unsigned(_mm_movemask_ps(__m128(mask)));
#else
  return unsigned((mask[0] & 1) | (mask[1] & 2) | (mask[2] & 4) | (mask[3] & 8));
#endif
}
// Eight lanes as two halves of four: built from the baseline instructions, these helpers compile
// to AVX code wherever they are inlined into it.
GEOMR_TSDF_INLINE F8 vsqrt(const F8& a) {
  const F4 low = vsqrt(F4(__builtin_shufflevector(a, a, 0, 1, 2, 3)));
  const F4 high = vsqrt(F4(__builtin_shufflevector(a, a, 4, 5, 6, 7)));
  return __builtin_shufflevector(low, high, 0, 1, 2, 3, 4, 5, 6, 7);
}
GEOMR_TSDF_INLINE unsigned laneBits(const I8& mask) {
  return laneBits(I4(__builtin_shufflevector(mask, mask, 0, 1, 2, 3))) |
         laneBits(I4(__builtin_shufflevector(mask, mask, 4, 5, 6, 7))) << 4;
}
/// The number of true lanes of `mask` (a bit count; the baseline target has no popcnt).
template <class I>
GEOMR_TSDF_INLINE unsigned laneCount(const I& mask) {
  unsigned b = laneBits(mask);
  b = b - ((b >> 1) & 0x55u);
  b = (b & 0x33u) + ((b >> 2) & 0x33u);
  return (b + (b >> 4)) & 0x0Fu;
}
/// floorToInt() lane by lane.
template <class F>
GEOMR_TSDF_INLINE IntOf<F> floorToInt(const F& x) {
  const IntOf<F> i = truncToInt(x);
  return i + IntOf<F>(x < toFloat(i));  // true is -1
}
template <class V, int... K>
GEOMR_TSDF_INLINE V shiftIn(const V& previous, const V& current, std::integer_sequence<int, K...>) {
  return __builtin_shufflevector(previous, current, (kWidth<V> - 1 + K)...);
}
/// Lane k of `current` moved to lane k + 1, the last lane of `previous` into lane 0: the values
/// of each lane's left neighbour in a row.
template <class V>
GEOMR_TSDF_INLINE V shiftIn(const V& previous, const V& current) {
  return shiftIn(previous, current, std::make_integer_sequence<int, kWidth<V>>());
}

/// The lane type F of a kernel, as a tag: no vector crosses a call between baseline and AVX2 code.
template <class F>
struct Lanes {
  using Type = F;
};

#ifdef GEOMR_TSDF_AVX2
bool hasAvx2() {
  static const bool avx2 = cv::checkHardwareSupport(CV_CPU_AVX2);
  return avx2;
}

/// fn(Lanes<F8>()) compiled for AVX2: flatten inlines fn and all it calls, so the whole kernel
/// is AVX2 code.
template <class Fn>
__attribute__((target("avx2"), flatten)) void callAvx2(Fn& fn) {
  fn(Lanes<F8>());
}
#endif

/// Calls a kernel fn(Lanes<F>()) (a generic lambda; F, the lane type, picks its build): with
/// eight lanes compiled for AVX2 where the CPU has AVX2 (as OpenCV dispatches its own kernels),
/// else with four.
template <class Fn>
void callBest(Fn&& fn) {
#ifdef GEOMR_TSDF_AVX2
  if (hasAvx2()) {
    callAvx2(fn);
    return;
  }
#endif
  fn(Lanes<F4>());
}

// --- integrate(), stage by stage ---------------------------------------------------------------

/// Stage 1 of integrate(): the frame's depth in a padded table (NaN border), so that later stages
/// read every neighbour of a pixel without a bounds test.
void copyDepth(const cv::Mat& depth, PaddedTable& out) {
  out.resize(depth.cols, depth.rows);
  tbb::parallel_for(
      tbb::blocked_range<int>(0, depth.rows, 32), [&](const tbb::blocked_range<int>& r) {
        for (int v = r.begin(); v < r.end(); ++v) {
          std::memcpy(out.row(v), depth.ptr<float>(v), sizeof(float) * std::size_t(depth.cols));
        }
      });
}

/// Blocks (block coordinates: voxel / 8) that one frame's truncation band touches.
struct TouchedBlocks {
  MaskTree blocks;
  std::size_t validPixels = 0;    ///< depth pixels in [minDepth, maxDepth]
  std::size_t pixelsInRange = 0;  ///< of which the band lies inside the volume's index range
};

/// Marks the blocks after `ca` that the segment from `ga` (in block `ca`) to `gb` (in block
/// `cb`, != ca) passes through, block index space: a 3D DDA (Amanatides & Woo 1987).
template <typename Mark>
inline void walkBlocks(const Eigen::Vector3f& ga, const Eigen::Vector3f& gb,
                       const Eigen::Vector3i& ca, const Eigen::Vector3i& cb, Mark& mark) {
  const Eigen::Vector3f dir = gb - ga;
  int cell[3] = {ca.x(), ca.y(), ca.z()}, step[3];
  float tMax[3], tDelta[3];
  for (int i = 0; i < 3; ++i) {
    step[i] = dir[i] > 0 ? 1 : -1;
    if (std::abs(dir[i]) < 1e-9f) {
      tMax[i] = tDelta[i] = std::numeric_limits<float>::infinity();
    } else {
      const float boundary = float(cell[i]) + (dir[i] > 0 ? 1.0f : 0.0f);
      tMax[i] = (boundary - ga[i]) / dir[i];
      tDelta[i] = 1.0f / std::abs(dir[i]);
    }
  }
  for (int guard = 0; guard < 64; ++guard) {
    const int axis = tMax[0] < tMax[1] ? (tMax[0] < tMax[2] ? 0 : 2) : (tMax[1] < tMax[2] ? 1 : 2);
    if (tMax[axis] > 1.0f) break;
    cell[axis] += step[axis];
    tMax[axis] += tDelta[axis];
    mark(Coord(cell[0], cell[1], cell[2]));
    if (cell[0] == cb.x() && cell[1] == cb.y() && cell[2] == cb.z()) break;
  }
}

/// Per-task scratch of findTouchedBlocks(): the blocks of the band ends of each pixel (block
/// coordinates of the near end x, y, z, then of the far end) of two rows, kNoBlock where a pixel
/// has no band.
struct BandRows {
  static constexpr std::int32_t kNoBlock = std::numeric_limits<std::int32_t>::min();
  int width = 0;                     ///< ints per array: the row, rounded up to lanes
  std::vector<std::int32_t> blocks;  ///< rows of even then odd v: 6 arrays each

  void reset(int cols) {
    width = (cols + kMaxLanes - 1) / kMaxLanes * kMaxLanes;
    blocks.resize(12 * std::size_t(width));
  }
  /// The first array of the row v.
  std::int32_t* block(int v) { return blocks.data() + std::size_t(6 * (v & 1)) * width; }
};

/// The frame's constants of findTouchedBlocks().
struct BandConstants {
  float rot[3][3];       ///< camera-to-world rotation
  float origin[3];       ///< camera centre, metres
  float toBlock = 0.0f;  ///< blocks per metre
  float half = 0.0f;     ///< half a voxel in blocks: cell centres are at integers
  float minD = 0.0f, maxD = 0.0f, trunc = 0.0f;
};

/// The blocks that the bands of rows [begin, end) touch, into `acc`, F pixels at a time; counts
/// the valid pixels and those whose band lies in the volume's range.
template <class F>
GEOMR_TSDF_INLINE void findBlocksInRows(const BandConstants& k, const PaddedTable& depth,
                                        const RayTable& rays, int begin, int end,
                                        openvdb::tree::ValueAccessor<MaskTree>& acc, BandRows& rows,
                                        std::size_t& valid, std::size_t& inRange) {
  using I = IntOf<F>;
  constexpr float kBlockLimit = kMaxBlockIndex - 1;  // the walk may round one block past an end
  // A local copy: stores into the scratch rows could otherwise alias the constants.
  const BandConstants c = k;
  const int cols = depth.cols;
  const std::size_t width = std::size_t(rows.width);
  Coord lastMarked(std::numeric_limits<int>::max());
  auto mark = [&](const Coord& b) {
    if (b != lastMarked) {
      acc.setValueOn(b);
      lastMarked = b;
    }
  };
  for (int v = begin; v < end; ++v) {
    const float* row = depth.row(v);
    const float* rx = rays.x.row(v);
    const float* ry = rays.y.row(v);
    const float* rn = rays.norm.row(v);
    std::int32_t* const blocks = rows.block(v);
    const std::int32_t* const blocksAbove = rows.block(v - 1);
    const I noneAbove = splat<I>(v == begin ? 0 : -1);  // nothing above a task's first row
    // End blocks of the previous F pixels (separate values, not an array: they stay in
    // registers).
    I left0 = splat<I>(BandRows::kNoBlock), left1 = left0, left2 = left0, left3 = left0;
    I left4 = left0, left5 = left0;
    // Lanes past the row's end read its border and the next row; they are neither counted nor
    // walked.
    for (int u = 0; u < cols; u += kWidth<F>) {
      const F d = load<F>(row + u), x = load<F>(rx + u), y = load<F>(ry + u);
      const F halfBand = c.trunc / load<F>(rn + u);  // truncation in units of z on this ray
      const F zNear = vmax(splat<F>(0.0f), d - halfBand), zFar = d + halfBand;
      const I ok = (d >= c.minD) & (d <= c.maxD) & (splat<I>(u) + laneIndex<I>() < cols);
      // Axis a of the point at depth z on the rays, block index space.
      auto bandEnd = [&](int a, const F& z) {
        const F dir = c.rot[a][0] * x + c.rot[a][1] * y + c.rot[a][2];
        return (c.origin[a] + dir * z) * c.toBlock + c.half;
      };
      const F e0 = bandEnd(0, zNear), e1 = bandEnd(1, zNear), e2 = bandEnd(2, zNear);
      const F e3 = bandEnd(0, zFar), e4 = bandEnd(1, zFar), e5 = bandEnd(2, zFar);
      const I inside = ok & (vabs(e0) <= kBlockLimit) & (vabs(e1) <= kBlockLimit) &
                       (vabs(e2) <= kBlockLimit) & (vabs(e3) <= kBlockLimit) &
                       (vabs(e4) <= kBlockLimit) & (vabs(e5) <= kBlockLimit);
      valid += laneCount(ok);
      inRange += laneCount(inside);
      I sameLeft = splat<I>(-1), sameAbove = noneAbove;
      auto endBlock = [&](const F& e, I& left, std::size_t i) {
        // No coordinate outside the range becomes an int.
        const I b = select(inside, floorToInt(select(inside, e, splat<F>(0.0f))),
                           splat<I>(BandRows::kNoBlock));
        store(blocks + i * width + u, b);
        sameLeft &= b == shiftIn(left, b);
        sameAbove &= b == load<I>(blocksAbove + i * width + u);
        left = b;
      };
      endBlock(e0, left0, 0);
      endBlock(e1, left1, 1);
      endBlock(e2, left2, 2);
      endBlock(e3, left3, 3);
      endBlock(e4, left4, 4);
      endBlock(e5, left5, 5);
      unsigned walk = laneBits(inside & ~(sameLeft | sameAbove));
      if (walk == 0) continue;
      float ends[6][kWidth<F>];
      store(ends[0], e0);
      store(ends[1], e1);
      store(ends[2], e2);
      store(ends[3], e3);
      store(ends[4], e4);
      store(ends[5], e5);
      for (; walk; walk &= walk - 1) {
        const int n = __builtin_ctz(walk);
        const std::int32_t* b = blocks + u + n;
        const Eigen::Vector3f ga(ends[0][n], ends[1][n], ends[2][n]);
        const Eigen::Vector3f gb(ends[3][n], ends[4][n], ends[5][n]);
        const Eigen::Vector3i ca(b[0], b[width], b[2 * width]);
        const Eigen::Vector3i cb(b[3 * width], b[4 * width], b[5 * width]);
        mark(Coord(ca.x(), ca.y(), ca.z()));
        if (ca != cb) walkBlocks(ga, gb, ca, cb, mark);
      }
    }
  }
}

/// Stage 2 of integrate(): the blocks the band [d - trunc, d + trunc] along each valid pixel's
/// ray passes through. Block b holds voxels 8b .. 8b + 7, whose cells cover the index-space
/// interval [8b - 0.5, 8b + 7.5). A band with an end outside the volume's index range (block
/// coordinates beyond kMaxBlockIndex - 1 on an axis, checked in float before the conversion to
/// int; non-finite ends fail it too) is skipped. Neighbouring pixels almost always share the
/// blocks of both ends of their segment: a pixel whose end blocks equal those of its left or
/// upper neighbour skips the walk (so each pair of end blocks of a task's rows is walked from
/// at least one of its pixels). The ends, their blocks and these comparisons run on several
/// pixels at a time (vector code), the walks on the pixels left over.
TouchedBlocks findTouchedBlocks(const PaddedTable& depth, const RayTable& rays,
                                const RigidTransform& cameraToWorld, float minD, float maxD,
                                float trunc, double voxelSize) {
  BandConstants k;
  const Eigen::Matrix3d& r = cameraToWorld.rotation();
  const Eigen::Vector3f t = cameraToWorld.translation().cast<float>();
  k.toBlock = float(1.0 / voxelSize) / kLeafDim;
  k.half = 0.5f / kLeafDim;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) k.rot[i][j] = float(r(i, j));
    k.origin[i] = t[i];
  }
  k.minD = minD;
  k.maxD = maxD;
  k.trunc = trunc;
  tbb::enumerable_thread_specific<MaskTree> masks;
  tbb::enumerable_thread_specific<BandRows> scratch;
  std::atomic<std::size_t> validPixels{0}, pixelsInRange{0};
  tbb::parallel_for(tbb::blocked_range<int>(0, depth.rows, 8),
                    [&](const tbb::blocked_range<int>& rr) {
                      openvdb::tree::ValueAccessor<MaskTree> acc(masks.local());
                      BandRows& rows = scratch.local();
                      rows.reset(depth.cols);
                      std::size_t valid = 0, inRange = 0;
                      callBest([&](auto lanes) {
                        findBlocksInRows<typename decltype(lanes)::Type>(
                            k, depth, rays, rr.begin(), rr.end(), acc, rows, valid, inRange);
                      });
                      validPixels += valid;
                      pixelsInRange += inRange;
                    });
  TouchedBlocks touched;
  touched.validPixels = validPixels.load();
  touched.pixelsInRange = pixelsInRange.load();
  for (MaskTree& mask : masks) touched.blocks.topologyUnion(mask);
  return touched;
}

/// The leaves of the three trees for the touched blocks, in one order.
struct BlockLeaves {
  std::vector<FloatLeaf*> tsdf, weight;
  std::vector<ColorLeaf*> color;  // empty without a colour grid
  std::size_t allocated = 0;      // blocks new to the volume
};

/// Stage 3 of integrate(): allocates the touched blocks in the three trees (serial: OpenVDB
/// trees are not safe to grow concurrently) and marks them dirty for extractMesh().
BlockLeaves allocateBlocks(const IntegrationTarget& target, const MaskTree& touched) {
  BlockLeaves leaves;
  openvdb::tree::ValueAccessor<FloatTree> tAcc(target.tsdf), wAcc(target.weight);
  std::optional<openvdb::tree::ValueAccessor<ColorTree>> cAcc;
  if (target.color) cAcc.emplace(*target.color);
  openvdb::tree::ValueAccessor<MaskTree> dirtyAcc(target.dirtyBlocks);
  const std::size_t count = touched.activeVoxelCount();
  leaves.tsdf.reserve(count);
  leaves.weight.reserve(count);
  if (cAcc) leaves.color.reserve(count);
  for (auto it = touched.cbeginValueOn(); it; ++it) {
    const Coord b = it.getCoord();  // block coordinates -> voxel coordinates of its origin
    const Coord origin(b.x() * kLeafDim, b.y() * kLeafDim, b.z() * kLeafDim);
    FloatLeaf* t = tAcc.probeLeaf(origin);
    if (!t) {
      t = tAcc.touchLeaf(origin);
      ++leaves.allocated;
    }
    leaves.tsdf.push_back(t);
    leaves.weight.push_back(wAcc.touchLeaf(origin));
    if (cAcc) leaves.color.push_back(cAcc->touchLeaf(origin));
    dirtyAcc.setValueOn(b);
  }
  return leaves;
}

/// observationWeights() of rows [begin, end), F pixels at a time. `jump`: the largest depth
/// step to a neighbour that is used (metres).
template <class F>
GEOMR_TSDF_INLINE void weightRows(const PaddedTable& depth, const RayTable& rays, float minD,
                                  float maxD, float jump, int begin, int end, PaddedTable& out) {
  using I = IntOf<F>;
  const int cols = depth.cols;
  const std::ptrdiff_t stride = std::ptrdiff_t(depth.stride);
  const F minW = splat<F>(kMinObservationWeight);
  for (int v = begin; v < end; ++v) {
    const float* d = depth.row(v);
    const float* x = rays.x.row(v);
    const float* y = rays.y.row(v);
    float* w = out.row(v);
    for (int u = 0; u < cols; u += kWidth<F>) {
      const F dc = load<F>(d + u);
      auto usable = [&](const F& dn) {
        return (dn >= minD) & (dn <= maxD) & (vabs(dn - dc) <= jump);
      };
      const std::ptrdiff_t l = u - 1, rr = u + 1, a = u - stride, b = u + stride;
      const F dr = load<F>(d + rr), dl = load<F>(d + l), db = load<F>(d + b), da = load<F>(d + a);
      const I right = usable(dr), left = usable(dl), below = usable(db), above = usable(da);
      const F cx = load<F>(x + u) * dc, cy = load<F>(y + u) * dc;
      // Central differences, one-sided where a neighbour is missing or across a depth jump.
      const F rx = select(right, load<F>(x + rr) * dr, cx);
      const F ry = select(right, load<F>(y + rr) * dr, cy), rz = select(right, dr, dc);
      const F lx = select(left, load<F>(x + l) * dl, cx);
      const F ly = select(left, load<F>(y + l) * dl, cy), lz = select(left, dl, dc);
      const F bx = select(below, load<F>(x + b) * db, cx);
      const F by = select(below, load<F>(y + b) * db, cy), bz = select(below, db, dc);
      const F ax = select(above, load<F>(x + a) * da, cx);
      const F ay = select(above, load<F>(y + a) * da, cy), az = select(above, da, dc);
      const F tux = rx - lx, tuy = ry - ly, tuz = rz - lz;
      const F tvx = bx - ax, tvy = by - ay, tvz = bz - az;
      const F nx = tuy * tvz - tuz * tvy, ny = tuz * tvx - tux * tvz;
      const F nz = tux * tvy - tuy * tvx;
      const F len2 = (nx * nx + ny * ny + nz * nz) * (cx * cx + cy * cy + dc * dc);
      const F dot = nx * cx + ny * cy + nz * dc;
      const I ok = (dc >= minD) & (dc <= maxD) & (right | left) & (below | above) & (len2 > 0.0f);
      // cos^2 where ok (the division runs on every lane).
      const F cos2 = dot * dot / select(ok, len2, splat<F>(1.0f));
      const F weight = select(ok, vmax(minW, cos2), minW);
      std::memcpy(w + u, &weight, sizeof(float) * std::size_t(std::min(kWidth<F>, cols - u)));
    }
  }
}

/// Stage 4 of integrate(): observation weights, cos^2 of the angle between the pixel's ray and
/// the measured surface (normal from central differences of the back-projected depth), at
/// least kMinObservationWeight. The error of a projective distance grows as 1 / cos (a depth
/// error, or half a pixel of lateral error, seen along a slanted ray), so cos^2 is its inverse
/// variance (KinectFusion weights by cos). Grazing rays also write negative distances just
/// outside a convex surface near its silhouette (behind the far end of a short chord); with unit
/// weights that pulls an analytic sphere outwards by up to 0.3 voxels, with cos^2 by about 0.1
/// (tests/fusion/test_tsdf.cpp). Neighbours off the image are the table's NaN border, which no
/// test accepts.
void observationWeights(const PaddedTable& depth, const RayTable& rays, float minD, float maxD,
                        float trunc, PaddedTable& out) {
  out.resize(depth.cols, depth.rows);
  tbb::parallel_for(tbb::blocked_range<int>(0, depth.rows, 8),
                    [&](const tbb::blocked_range<int>& r) {
                      callBest([&](auto lanes) {
                        weightRows<typename decltype(lanes)::Type>(
                            depth, rays, minD, maxD, 0.5f * trunc, r.begin(), r.end(), out);
                      });
                    });
}

/// Stage 5 of integrate(): the projective update of every voxel of a block, with the frame's
/// constants (camera frame: x right, y down, z forward; pixels; metres).
struct ProjectiveUpdate {
  Eigen::Matrix3f rcw;                  ///< world-to-camera rotation
  Eigen::Vector3f tcw;                  ///< world-to-camera translation
  Eigen::Vector3f stepX, stepY, stepZ;  ///< camera-frame offset of one voxel along world x, y, z
  float voxel = 0.0f, fx = 0.0f, fy = 0.0f, cx = 0.0f, cy = 0.0f;
  float uMax = 0.0f, vMax = 0.0f;  ///< projections at or beyond these miss the image
  float minD = 0.0f, maxD = 0.0f, trunc = 0.0f, maxW = 0.0f;
  float zSkip = 0.0f;     ///< voxels nearer than this cannot be in front of a valid depth's band
  float edgeJump = 0.0f;  ///< largest depth step inside a patch that is interpolated
  const std::array<double, 5>* distortion = nullptr;  ///< null without lens distortion
  const float* depth = nullptr;         ///< padded depth table, pixel (0, 0) at depth[0]
  const float* weights = nullptr;       ///< padded observation weights, same layout
  std::ptrdiff_t stride = 0;            ///< of both tables
  const std::uint8_t* color = nullptr;  ///< RGB; null: no colour update
  std::size_t colorStride = 0;

  static ProjectiveUpdate forFrame(const PaddedTable& depth, const PaddedTable& weights,
                                   const cv::Mat& color, const CameraIntrinsics& k,
                                   const RigidTransform& cameraToWorld,
                                   const TsdfVolumeOptions& o) {
    ProjectiveUpdate p;
    const Eigen::Matrix3d rwc = cameraToWorld.rotation();
    p.rcw = rwc.transpose().cast<float>();
    p.tcw = (-(rwc.transpose() * cameraToWorld.translation())).cast<float>();
    p.voxel = float(o.voxelSize);
    p.stepX = p.rcw.col(0) * p.voxel;
    p.stepY = p.rcw.col(1) * p.voxel;
    p.stepZ = p.rcw.col(2) * p.voxel;
    p.fx = float(k.fx), p.fy = float(k.fy), p.cx = float(k.cx), p.cy = float(k.cy);
    p.uMax = float(depth.cols) - 0.5f;
    p.vMax = float(depth.rows) - 0.5f;
    p.minD = float(o.minDepth), p.maxD = float(o.maxDepth), p.trunc = float(o.truncation);
    p.maxW = o.maxWeight;
    p.zSkip = std::max(p.minD - p.trunc, 1e-6f);
    p.edgeJump = 0.5f * p.trunc;
    if (k.hasDistortion()) p.distortion = &k.distortion;
    p.depth = depth.row(0);
    p.weights = weights.row(0);
    p.stride = std::ptrdiff_t(depth.stride);
    if (!color.empty()) {
      p.color = color.ptr<std::uint8_t>();
      p.colorStride = color.step1();
    }
    return p;
  }

  /// Updates the observed voxels of blocks [begin, end) of `leaves`: running weighted averages
  /// of the truncated distance and (kColor) of the colour, F lanes at a time (F4 or F8).
  /// kBilinear: interpolateDepth.
  template <bool kBilinear, bool kColor, class F>
  GEOMR_TSDF_INLINE void updateBlocks(const BlockLeaves& leaves, std::size_t begin,
                                      std::size_t end) const {
    // A local copy, not `this`: the compiler must otherwise reload every constant after each
    // store through a float pointer (it may alias them).
    const ProjectiveUpdate c = *this;
    for (std::size_t l = begin; l < end; ++l) {
      c.updateBlock<kBilinear, kColor, F>(*leaves.tsdf[l], *leaves.weight[l],
                                          kColor ? leaves.color[l] : nullptr);
    }
  }

 private:
  /// Where F voxels of a row project (lane by lane).
  template <class F>
  struct Projection {
    using I = IntOf<F>;
    F z, scale;  ///< depth (metres) and |ray| per unit z
    I in;        ///< projects into the image, not nearer than zSkip
    // Pixel (u, v) = (u0 + au, v0 + av): the patch (u0, v0) .. (u0 + 1, v0 + 1) around it and
    // the nearest pixel (u0 + du, v0 + dv); table indices of (u0, v0) and of the nearest pixel.
    F au, av;
    I u0, v0, du, dv, cell, nearest;
  };

  /// Projects the voxels at camera-frame points p0 + lanes[k] stepZ.
  template <class F>
  GEOMR_TSDF_INLINE Projection<F> project(const Eigen::Vector3f& p0, const F& lanes) const {
    Projection<F> p;
    const F x = p0.x() + stepZ.x() * lanes, y = p0.y() + stepZ.y() * lanes;
    p.z = p0.z() + stepZ.z() * lanes;
    const F invZ = 1.0f / vmax(p.z, splat<F>(1e-6f));
    const F xn = x * invZ, yn = y * invZ;
    F u = fx * xn + cx, v = fy * yn + cy;
    p.scale = vsqrt(1.0f + xn * xn + yn * yn);
    if (distortion) distort(u, v);
    p.in = (p.z >= zSkip) & (u >= -0.5f) & (u < uMax) & (v >= -0.5f) & (v < vMax);
    // Lanes off the image look at pixel (0, 0), and the update discards them: no coordinate
    // outside the image becomes an int. In lanes have u, v >= -0.5, so u0, v0 >= 0.
    const F uc = select(p.in, u, splat<F>(0.0f)), vc = select(p.in, v, splat<F>(0.0f));
    p.u0 = truncToInt(uc);
    p.v0 = truncToInt(vc);
    p.au = uc - toFloat(p.u0);
    p.av = vc - toFloat(p.v0);
    p.du = (p.au >= 0.5f) & 1;
    p.dv = (p.av >= 0.5f) & 1;
    const int step = int(stride);
    p.cell = p.v0 * step + p.u0;
    p.nearest = p.cell + p.du + p.dv * step;
    return p;
  }

  /// Bilinear depth inside a continuous 2 x 2 patch (all four valid, within edgeJump of each
  /// other) near the band, where sdfNearest < trunc + margin; `dn`, the nearest pixel's depth,
  /// elsewhere. The tests are written so that a NaN (the table's border among them) fails them.
  template <class F>
  GEOMR_TSDF_INLINE F bilinearDepth(const Projection<F>& p, const F& dn, const F& sdfNearest,
                                    const F& margin) const {
    const F d00 = gather(depth, p.cell), d01 = gather(depth + 1, p.cell);
    const F d10 = gather(depth + stride, p.cell), d11 = gather(depth + stride + 1, p.cell);
    const F lo = vmin(vmin(d00, d01), vmin(d10, d11));
    const F hi = vmax(vmax(d00, d01), vmax(d10, d11));
    const IntOf<F> patch = (sdfNearest < trunc + margin) & (p.au >= 0.0f) & (p.av >= 0.0f) &
                           (d00 >= minD) & (d01 >= minD) & (d10 >= minD) & (d11 >= minD) &
                           (hi - lo < edgeJump);
    const F top = d00 + p.au * (d01 - d00), bottom = d10 + p.au * (d11 - d10);
    return select(patch, top + p.av * (bottom - top), dn);
  }

  /// F voxels of a row along z (contiguous in the leaf buffers): lane k at camera-frame point
  /// p0 + lanes[k] stepZ. Returns the voxels updated (bit k for lane k).
  template <bool kBilinear, bool kColor, class F>
  GEOMR_TSDF_INLINE unsigned updateLanes(const Eigen::Vector3f& p0, const F& lanes,
                                         float* __restrict tRow, float* __restrict wRow,
                                         openvdb::Vec3s* __restrict cRow) const {
    using I = IntOf<F>;
    const Projection<F> p = project(p0, lanes);
    if (laneBits(p.in) == 0) return 0;
    // Measured depth: the nearest pixel's, or bilinear between pixel centres (the measured
    // surface, not the staircase of the nearest pixel). Bilinear depth moves d by less than
    // edgeJump: "far behind" is decided on the nearest pixel, and depth is interpolated only
    // near the band.
    const F dn = gather(depth, p.nearest);
    const F sdfNearest = (dn - p.z) * p.scale, margin = edgeJump * p.scale;
    const I candidate = p.in & (dn >= minD) & (dn <= maxD) & ~(sdfNearest < -trunc - margin);
    if (laneBits(candidate) == 0) return 0;  // nothing to read further (the common case behind)
    const F d = kBilinear ? bilinearDepth(p, dn, sdfNearest, margin) : dn;
    const F sdf = (d - p.z) * p.scale;
    const I update = candidate & ~(sdf < -trunc);
    // Running weighted averages (every lane computes, updated lanes store).
    const F wObs = gather(weights, p.nearest);
    const F obs = vmin(sdf, splat<F>(trunc));
    const F t = load<F>(tRow), w = load<F>(wRow);
    const F wNew = w + wObs;
    const F inv = 1.0f / wNew;
    store(tRow, select(update, (t * w + obs * wObs) * inv, t));
    store(wRow, select(update, vmin(wNew, splat<F>(maxW)), w));
    if (kColor) {
      // Colour only from observations inside the band: free space in front says nothing about
      // the surface's colour (and skipping it saves much of the colour traffic).
      for (unsigned band = laneBits(update & (sdf < trunc)); band; band &= band - 1) {
        const int k = __builtin_ctz(band);
        const std::uint8_t* rgb = color + std::size_t(p.v0[k] + p.dv[k]) * colorStride +
                                  3 * std::size_t(p.u0[k] + p.du[k]);
        openvdb::Vec3s& avg = cRow[k];
        avg = openvdb::Vec3s((avg.x() * w[k] + float(rgb[0]) * wObs[k]) * inv[k],
                             (avg.y() * w[k] + float(rgb[1]) * wObs[k]) * inv[k],
                             (avg.z() * w[k] + float(rgb[2]) * wObs[k]) * inv[k]);
      }
    }
    return laneBits(update);
  }

  /// Applies the lens distortion to projections (u, v) (scalar: depth cameras rarely have one).
  template <class F>
  GEOMR_TSDF_INLINE void distort(F& u, F& v) const {
    for (int k = 0; k < kWidth<F>; ++k) {
      double xd = (u[k] - cx) / fx, yd = (v[k] - cy) / fy;
      distortNormalised(*distortion, xd, yd);
      u[k] = fx * float(xd) + cx;
      v[k] = fy * float(yd) + cy;
    }
  }

  /// One block: its 64 rows of 8 voxels along z, F lanes at a time. Voxel (i, j, k) of a leaf is
  /// at buffer offset 64 i + 8 j + k, so row (i, j) is byte j of word i of the value masks.
  template <bool kBilinear, bool kColor, class F>
  GEOMR_TSDF_INLINE void updateBlock(FloatLeaf& tLeaf, FloatLeaf& wLeaf, ColorLeaf* cLeaf) const {
    float* tBuf = tLeaf.buffer().data();
    float* wBuf = wLeaf.buffer().data();
    openvdb::Vec3s* cBuf = kColor ? cLeaf->buffer().data() : nullptr;
    const Coord& origin = tLeaf.origin();
    const Eigen::Vector3f base =
        rcw * (Eigen::Vector3f(float(origin.x()), float(origin.y()), float(origin.z())) * voxel) +
        tcw;
    for (int i = 0; i < kLeafDim; ++i) {
      std::uint64_t touched = 0;  // word i of the value masks
      for (int j = 0; j < kLeafDim; ++j) {
        const Eigen::Vector3f p0 = base + stepX * float(i) + stepY * float(j);
        // The colour rows are read sparsely (in the band only), which the hardware prefetcher
        // does not follow: fetch the row two rows ahead (96 bytes, up to 3 cache lines).
        if (kColor && i * kLeafDim + j + 2 < kLeafDim * kLeafDim) {
          const char* ahead = reinterpret_cast<const char*>(cBuf + ((i << 6) | (j << 3)) + 16);
          __builtin_prefetch(ahead, 1);
          __builtin_prefetch(ahead + 64, 1);
          __builtin_prefetch(ahead + 95, 1);
        }
        for (int k = 0; k < kLeafDim; k += kWidth<F>) {
          const int n = (i << 6) | (j << 3) | k;
          const unsigned bits = updateLanes<kBilinear, kColor>(
              p0, laneIndex<F>() + float(k), tBuf + n, wBuf + n, kColor ? cBuf + n : nullptr);
          touched |= std::uint64_t(bits) << n % 64;
        }
      }
      tLeaf.getValueMask().template getWord<std::uint64_t>(i) |= touched;
      wLeaf.getValueMask().template getWord<std::uint64_t>(i) |= touched;
      if (kColor) cLeaf->getValueMask().template getWord<std::uint64_t>(i) |= touched;
    }
  }
};

/// update.updateBlocks() of blocks [begin, end) in its best build (callBest()).
template <bool kBilinear, bool kColor>
void updateBlockRange(const ProjectiveUpdate& update, const BlockLeaves& leaves, std::size_t begin,
                      std::size_t end) {
  callBest([&](auto lanes) {
    update.updateBlocks<kBilinear, kColor, typename decltype(lanes)::Type>(leaves, begin, end);
  });
}

/// Stage 5 of integrate(): `update` of every touched block, a few blocks per task.
void updateBlocks(const BlockLeaves& leaves, const ProjectiveUpdate& update, bool bilinear,
                  bool hasColorGrid) {
  const bool useColor = update.color != nullptr;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.tsdf.size(), 4),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      if (bilinear && useColor) {
                        updateBlockRange<true, true>(update, leaves, r.begin(), r.end());
                      } else if (bilinear) {
                        updateBlockRange<true, false>(update, leaves, r.begin(), r.end());
                      } else if (useColor) {
                        updateBlockRange<false, true>(update, leaves, r.begin(), r.end());
                      } else {
                        updateBlockRange<false, false>(update, leaves, r.begin(), r.end());
                      }
                    });
  // Blocks touched by a colourless frame still need the colour grid's topology.
  if (hasColorGrid && !useColor) {
    for (std::size_t l = 0; l < leaves.tsdf.size(); ++l) {
      leaves.color[l]->setValueMask(leaves.tsdf[l]->getValueMask());
    }
  }
}

}  // namespace

void PaddedTable::resize(int c, int r) {
  if (c == cols && r == rows) return;
  cols = c;
  rows = r;
  stride = std::size_t(c) + 2;
  // A few more floats: the lanes past the end of the last group of a row below the image read
  // beyond the border.
  values.assign(stride * (std::size_t(r) + 2) + 2 * kMaxLanes,
                std::numeric_limits<float>::quiet_NaN());
}

const RayTable& Integrator::rayTable(const CameraIntrinsics& k) {
  if (mRaysFor && *mRaysFor == k) return mRays;
  mRays.x.resize(k.width, k.height);
  mRays.y.resize(k.width, k.height);
  mRays.norm.resize(k.width, k.height);
  tbb::parallel_for(0, k.height, [&](int v) {
    float* x = mRays.x.row(v);
    float* y = mRays.y.row(v);
    float* norm = mRays.norm.row(v);
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d r = k.backproject(u, v, 1.0);
      x[u] = float(r.x());
      y[u] = float(r.y());
      norm[u] = Eigen::Vector3f(x[u], y[u], 1.0f).norm();
    }
  });
  mRaysFor = k;
  return mRays;
}

IntegrationStats Integrator::integrate(const IntegrationTarget& target, const TsdfVolumeOptions& o,
                                       const cv::Mat& depth, const CameraIntrinsics& k,
                                       const RigidTransform& cameraToWorld, const cv::Mat& color) {
  const Stopwatch total;
  const float minD = float(o.minDepth), maxD = float(o.maxDepth), trunc = float(o.truncation);
  const RayTable& rays = rayTable(k);

  IntegrationStats stats;
  copyDepth(depth, mDepth);
  const TouchedBlocks touched =
      findTouchedBlocks(mDepth, rays, cameraToWorld, minD, maxD, trunc, o.voxelSize);
  stats.validPixels = touched.validPixels;
  if (stats.validPixels == 0) {
    throw InputError("TSDF integrate: the depth image has no valid pixel in [" +
                     std::to_string(o.minDepth) + ", " + std::to_string(o.maxDepth) + "] m");
  }
  if (touched.pixelsInRange == 0) {
    const Eigen::Vector3d& t = cameraToWorld.translation();
    std::ostringstream s;
    s << "TSDF integrate: none of the " << stats.validPixels
      << " valid depth pixels lies inside the volume's range (|x|, |y|, |z| <= "
      << kMaxVoxelIndex * o.voxelSize << " m, " << kMaxVoxelIndex
      << " voxels, around the world origin); camera at (" << t.x() << ", " << t.y() << ", " << t.z()
      << ") m";
    throw InputError(s.str());
  }
  // The allocation is serial: the weights run beside it.
  BlockLeaves leaves;
  tbb::parallel_invoke(
      [&] {
        leaves = allocateBlocks(target, touched.blocks);
        stats.allocateMs = total.elapsedMs();
      },
      [&] {
        if (o.angleWeighting) {
          observationWeights(mDepth, rays, minD, maxD, trunc, mWeights);
        } else {
          mWeights.resize(depth.cols, depth.rows);
          for (int v = 0; v < depth.rows; ++v) std::fill_n(mWeights.row(v), depth.cols, 1.0f);
        }
      });
  stats.blocks = leaves.tsdf.size();
  stats.newBlocks = leaves.allocated;
  const Stopwatch update;
  const bool bilinear = o.interpolateDepth && depth.cols >= 2 && depth.rows >= 2;
  const cv::Mat frameColor = target.color ? color : cv::Mat();  // no colour grid, no colour
  updateBlocks(leaves,
               ProjectiveUpdate::forFrame(mDepth, mWeights, frameColor, k, cameraToWorld, o),
               bilinear, target.color != nullptr);
  stats.updateMs = update.elapsedMs();
  stats.totalMs = total.elapsedMs();
  return stats;
}

}  // namespace geomr::tsdf
