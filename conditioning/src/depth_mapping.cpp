// Depth-to-colour mapping (docs/design.md section 3 step 1) and the common field of view
// (docs/design.md section 3 step 2).
//
// The mapping runs in three passes so that each parallelises without locks and the result does
// not depend on the number of threads (a z-buffer minimum and a shadow OR do not depend on the
// order in which samples arrive):
//  1. project every valid depth pixel into the colour image and find the depth discontinuities
//     whose two sides bound a depth shadow (parallel over depth rows);
//  2. rasterise quads, then points, then shadow segments into horizontal stripes of the colour
//     image (parallel over stripes; a stripe writes only its own rows);
//  3. label the colour pixels (parallel over rows).
// The per-pixel work of each pass runs four or two samples at a time (OpenCV's universal
// intrinsics, or loops written for GCC's vectoriser) with the scalar code's operations in the same
// order, so the result is bit for bit that of the scalar code; rare cases (a quad with several
// pixel centres or a centre on an edge, a shadow-segment candidate) take the scalar code itself.
// At one thread pass 2 is a single stripe.

#include "geomr/conditioning/depth_mapping.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

void DepthMappingOptions::validate() const {
  // Written as !(x >= 0) so that NaN fails too.
  if (!(shadowJumpBase >= 0.0f) || !(shadowJumpPerMetre >= 0.0f) ||
      !std::isfinite(shadowJumpBase) || !std::isfinite(shadowJumpPerMetre)) {
    std::ostringstream s;
    s << "depth mapping: shadowJumpBase = " << shadowJumpBase
      << " and shadowJumpPerMetre = " << shadowJumpPerMetre << " must be finite and >= 0";
    throw PreconditionError(s.str());
  }
}

namespace {

/// Points closer than this to the colour camera's image plane (metres) are not projected: the
/// projection is singular at z = 0 and meaningless behind the camera.
constexpr double kMinDepth = 1e-6;
/// Projections farther than this outside the image (pixels) count as unmapped: they can cover no
/// colour pixel except through a quad spanning the whole image edge-on, and keeping them bounded
/// keeps every float-to-int conversion of pixel coordinates defined.
constexpr double kFarOutside = 1 << 20;
/// Longest run of invalid depth pixels (along a row or column) whose two valid ends are still
/// taken as the two sides of one discontinuity. A structured-light sensor leaves its own shadow
/// (no projected pattern) beside foreground edges, f * b * (1/z_near - 1/z_far) pixels wide: for
/// a Kinect v1 (f ~ 580 px, projector baseline b ~ 7.5 cm) about 43 px for 0.8 m against 4 m.
/// Longer invalid runs are ordinary holes.
constexpr int kMaxShadowGap = 48;

inline bool validDepth(float z) { return z > 0.0f && std::isfinite(z); }

/// Undistorted normalised rays of a depth camera: (x, y) = backproject(u, v, 1) of every pixel,
/// and the rays of the image outline (its outer pixel edges, one sample per pixel so that
/// distortion bends it) for the field-of-view footprint. Double precision: with equal intrinsics
/// and an identity transform a pixel must land back on its own centre.
struct RayTable {
  CameraIntrinsics intrinsics;
  std::vector<double> x, y;              // per pixel, row-major (separate, for SIMD loads)
  std::vector<Eigen::Vector3d> outline;  // z = 1, clockwise from the top-left corner
};

std::shared_ptr<const RayTable> buildRayTable(const CameraIntrinsics& k) {
  auto table = std::make_shared<RayTable>();
  table->intrinsics = k;
  table->x.resize(static_cast<std::size_t>(k.width) * k.height);
  table->y.resize(table->x.size());
  double *xs = table->x.data(), *ys = table->y.data();
  // Without distortion the ray is (u - cx) / fx exactly as backproject() computes it; with
  // distortion backproject() inverts it iteratively (cv::undistortPoints' fixed point, 20
  // iterations per pixel, ~60 ms for VGA on one core), which is why the table is cached.
  cv::parallel_for_(cv::Range(0, k.height), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      for (int u = 0; u < k.width; ++u) {
        const Eigen::Vector3d ray = k.backproject(u, v, 1.0);
        const std::size_t i = static_cast<std::size_t>(v) * k.width + u;
        xs[i] = ray.x();
        ys[i] = ray.y();
      }
    }
  });
  const double w = k.width, h = k.height;
  auto& outline = table->outline;
  outline.reserve(2 * static_cast<std::size_t>(k.width + k.height));
  for (int i = 0; i < k.width; ++i) outline.push_back(k.backproject(i - 0.5, -0.5, 1.0));
  for (int i = 0; i < k.height; ++i) outline.push_back(k.backproject(w - 0.5, i - 0.5, 1.0));
  for (int i = 0; i < k.width; ++i) outline.push_back(k.backproject(w - 0.5 - i, h - 0.5, 1.0));
  for (int i = 0; i < k.height; ++i) outline.push_back(k.backproject(-0.5, h - 0.5 - i, 1.0));
  return table;
}

/// The ray table of `k`, from a small process-wide cache: a sequence has one depth camera, and
/// undistorting its rays costs far more than mapping a frame. Thread-safe; entries are immutable
/// and shared, so a table stays valid while a caller uses it even if the cache drops it.
std::shared_ptr<const RayTable> rayTable(const CameraIntrinsics& k) {
  constexpr std::size_t kCacheSize = 4;
  static std::mutex mutex;
  static std::vector<std::shared_ptr<const RayTable>> cache;  // most recently used first
  std::lock_guard<std::mutex> lock(mutex);
  for (std::size_t i = 0; i < cache.size(); ++i) {
    if (cache[i]->intrinsics == k) {
      std::rotate(cache.begin(), cache.begin() + static_cast<std::ptrdiff_t>(i),
                  cache.begin() + static_cast<std::ptrdiff_t>(i) + 1);
      return cache.front();
    }
  }
  auto table = buildRayTable(k);
  cache.insert(cache.begin(), table);
  if (cache.size() > kCacheSize) cache.pop_back();
  return table;
}

/// Rigid transform plus colour projection with the same model as CameraIntrinsics::project()
/// (Brown-Conrady, OpenCV's coefficient order), unpacked into plain members so that the per-pixel
/// loop (projectRow) keeps them in registers.
struct Projector {
  double r00, r01, r02, r10, r11, r12, r20, r21, r22;
  double tx, ty, tz;
  double fx, fy, cx, cy;
  std::array<double, 5> distortion;
  bool distorted;

  Projector(const RigidTransform& depthToColor, const CameraIntrinsics& color) {
    const Eigen::Matrix3d& r = depthToColor.rotation();
    r00 = r(0, 0), r01 = r(0, 1), r02 = r(0, 2);
    r10 = r(1, 0), r11 = r(1, 1), r12 = r(1, 2);
    r20 = r(2, 0), r21 = r(2, 1), r22 = r(2, 2);
    tx = depthToColor.translation().x();
    ty = depthToColor.translation().y();
    tz = depthToColor.translation().z();
    fx = color.fx, fy = color.fy, cx = color.cx, cy = color.cy;
    distortion = color.distortion;
    distorted = color.hasDistortion();
  }

  /// Projects the colour-frame point (px, py, pz); false unless pz > kMinDepth.
  template <bool kDistorted>
  bool project(double px, double py, double pz, double& u, double& v) const {
    if (!(pz > kMinDepth)) return false;
    const double inverseZ = 1.0 / pz;
    double xn = px * inverseZ, yn = py * inverseZ;
    if constexpr (kDistorted) distortNormalised(distortion, xn, yn);
    u = fx * xn + cx;
    v = fy * yn + cy;
    return true;
  }

  bool project(const Eigen::Vector3d& p, double& u, double& v) const {
    return distorted ? project<true>(p.x(), p.y(), p.z(), u, v)
                     : project<false>(p.x(), p.y(), p.z(), u, v);
  }
};

/// One depth sample in the colour image: pixel coordinates, colour-frame z (0: not mapped) and
/// 1 / z.
struct Projected {
  float u, v, z, inverseZ;
};

/// The two sides of a depth discontinuity (depth pixel indices, row-major); the unmapped colour
/// pixels on the segment between their projections are depth shadow.
struct Segment {
  int from, to;
};

void checkInput(const cv::Mat& depth, const CameraIntrinsics& depthIntrinsics,
                const CameraIntrinsics& colorIntrinsics, const RigidTransform& depthToColor) {
  depthIntrinsics.validate("depth mapping: depth camera");
  colorIntrinsics.validate("depth mapping: colour camera");
  requireImage(depth, CV_32FC1, cv::Size(depthIntrinsics.width, depthIntrinsics.height),
               "depth mapping", "the depth (metres, of the depth intrinsics' size)");
  if (!depthToColor.rotation().allFinite() || !depthToColor.translation().allFinite()) {
    throw InputError("depth mapping: depthToColor has non-finite entries");
  }
}

/// Median of the valid depth, sampled on every fourth row and column (plenty for the
/// field-of-view footprint, and 16x cheaper; all pixels when that sample has none); 0 when no
/// pixel is valid. `values` is scratch memory.
double medianValidDepth(const cv::Mat& depth, std::vector<float>& values) {
  values.clear();
  for (const int stride : {4, 1}) {
    values.reserve(depth.total() / static_cast<std::size_t>(stride * stride) + 1);
    for (int v = 0; v < depth.rows; v += stride) {
      const float* row = depth.ptr<float>(v);
      for (int u = 0; u < depth.cols; u += stride) {
        if (validDepth(row[u])) values.push_back(row[u]);
      }
    }
    if (!values.empty()) break;
  }
  if (values.empty()) return 0.0;
  auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

/// Colour pixels inside the depth camera's field of view (255): the outline of the depth image
/// (RayTable::outline) back-projected to a plane at the frame's median valid depth, projected into
/// the colour image and filled. Parallax makes the true footprint depend on the (often unknown)
/// depth of each border pixel; the median is the depth most of the scene has, so the outline is
/// right where the border sees the bulk of the scene and off by the parallax difference
/// f * b * |1/z - 1/z_median| elsewhere (under 7 px for NYU's 2.5 cm baseline at its nearest
/// 1.4 m). Without any valid depth the outline is projected at infinite depth (directions only:
/// the translation drops out).
void fieldOfViewMask(const RayTable& rays, const CameraIntrinsics& colorK,
                     const RigidTransform& depthToColor, const Projector& projector,
                     double medianDepth, cv::Mat& mask) {
  mask.create(colorK.height, colorK.width, CV_8UC1);
  mask.setTo(cv::Scalar(0));
  // Sub-pixel polygon vertices (cv::fillPoly's `shift`), clamped far outside the image so that
  // the fixed-point coordinates cannot overflow; a clamp that far out does not move the part of
  // an edge that crosses the image for any realistic lens.
  constexpr int kShift = 4;
  constexpr double kScale = 1 << kShift;
  const double limit = 8.0 * std::max(colorK.width, colorK.height);
  std::vector<cv::Point> polygon;
  polygon.reserve(rays.outline.size());
  for (const Eigen::Vector3d& ray : rays.outline) {
    const Eigen::Vector3d p = medianDepth > 0.0
                                  ? Eigen::Vector3d(depthToColor * (medianDepth * ray))
                                  : Eigen::Vector3d(depthToColor.rotation() * ray);
    double u, v;
    if (!projector.project(p, u, v)) continue;
    u = std::clamp(u, -limit, limit);
    v = std::clamp(v, -limit, limit);
    polygon.emplace_back(static_cast<int>(std::lround(u * kScale)),
                         static_cast<int>(std::lround(v * kScale)));
  }
  if (polygon.size() >= 3) {
    const cv::Point* points = polygon.data();
    const int count = static_cast<int>(polygon.size());
    cv::fillPoly(mask, &points, &count, 1, cv::Scalar(255), cv::LINE_8, kShift);
  }
}

inline int floorToInt(float x) {
  const int i = static_cast<int>(x);  // truncates towards zero
  return i - (x < static_cast<float>(i) ? 1 : 0);
}
inline int ceilToInt(float x) {
  const int i = static_cast<int>(x);
  return i + (x > static_cast<float>(i) ? 1 : 0);
}
inline int roundToInt(float x) { return floorToInt(x + 0.5f); }

/// Edge function of the directed edge p -> q at pixel (x, y): twice the signed area of
/// (p, q, (x, y)), positive inside a triangle of positive area (Pineda 1988). Written so that the
/// reversed edge q -> p gives exactly the negated value in floating point (the same two products,
/// swapped), which makes the fill rule below exact.
inline float edgeFunction(const Projected& p, const Projected& q, float x, float y) {
  return (p.u - x) * (q.v - y) - (q.u - x) * (p.v - y);
}

/// Top-left fill rule (as in Direct3D and OpenGL rasterisers): a pixel centre exactly on an edge
/// belongs to the triangle whose edge function increases to the right, or downwards for a
/// horizontal edge. The neighbour across a shared edge has the exactly negated gradient, so a
/// pixel centre on a shared edge or vertex of the quad mesh is drawn exactly once: no cracks, no
/// double cover.
inline bool ownsEdge(const Projected& p, const Projected& q, float orientation) {
  const float a = orientation * (p.v - q.v);  // d(edge function) / dx
  const float b = orientation * (q.u - p.u);  // d(edge function) / dy
  return a > 0.0f || (a == 0.0f && b > 0.0f);
}

inline bool insideEdge(float e, bool owned) { return (e > 0.0f) | ((e == 0.0f) & owned); }

/// Rasterises the quad a = (u, v), b = (u + 1, v), c = (u, v + 1), d = (u + 1, v + 1) as the
/// triangles (a, b, d) and (a, d, c) into the z-buffer rows [y0, y1).
///
/// Depth is interpolated as 1 / z, which is affine in the image for a planar triangle seen by a
/// pinhole camera (perspective-correct interpolation: Heckbert and Moreton 1991); a pixel centre
/// on a vertex takes the vertex depth exactly, so that equal cameras reproduce the input bit for
/// bit. The pixel range is half-open ([ceil(min), ceil(max))): under the top-left rule no
/// triangle owns a pixel centre on its right-most or bottom-most extent. A quad of a colour grid
/// about as fine as the depth grid holds zero to two pixel centres, so the coverage tests are
/// written without branches (bitwise &, |) to spare the mispredictions of short-circuit logic.
void rasteriseQuad(const Projected& a, const Projected& b, const Projected& c, const Projected& d,
                   cv::Mat& zbuf, int y0, int y1) {
  const int xs = std::max(0, ceilToInt(std::min(std::min(a.u, b.u), std::min(c.u, d.u))));
  const int xe = std::min(zbuf.cols, ceilToInt(std::max(std::max(a.u, b.u), std::max(c.u, d.u))));
  if (xs >= xe) return;
  const int ys = std::max(y0, ceilToInt(std::min(std::min(a.v, b.v), std::min(c.v, d.v))));
  const int ye = std::min(y1, ceilToInt(std::max(std::max(a.v, b.v), std::max(c.v, d.v))));
  if (ys >= ye) return;
  if (xe - xs == 1 && ye - ys == 1 && a.u == static_cast<float>(xs) &&
      a.v == static_cast<float>(ys)) {
    // The only pixel centre is vertex a itself (coinciding grids, as for registered cameras):
    // every triangle around a gives it a's depth, so skip the edge tests.
    float& z = zbuf.ptr<float>(ys)[xs];
    z = std::min(z, a.z);
    return;
  }
  // Signs of the two areas, so that a mirroring transform works too; a degenerate (edge-on)
  // triangle covers nothing (its neighbours and the point splats cover its pixels).
  const float area1 = (b.u - a.u) * (d.v - a.v) - (d.u - a.u) * (b.v - a.v);
  const float area2 = (d.u - a.u) * (c.v - a.v) - (c.u - a.u) * (d.v - a.v);
  const float o1 = area1 >= 0.0f ? 1.0f : -1.0f, o2 = area2 >= 0.0f ? 1.0f : -1.0f;
  const bool live1 = area1 != 0.0f, live2 = area2 != 0.0f;
  for (int y = ys; y < ye; ++y) {
    float* row = zbuf.ptr<float>(y);
    const float fy = static_cast<float>(y);
    for (int x = xs; x < xe; ++x) {
      const float fx = static_cast<float>(x);
      // Edge functions: in (a, b, d) the weight of a vertex is the edge function of the edge
      // opposite it (a: b->d, b: d->a, d: a->b); likewise in (a, d, c). The shared diagonal is
      // evaluated once: d->a is exactly the negated a->d.
      const float diagonal = edgeFunction(a, d, fx, fy);
      const float eBD = o1 * edgeFunction(b, d, fx, fy), eDA = -o1 * diagonal,
                  eAB = o1 * edgeFunction(a, b, fx, fy);
      const float eDC = o2 * edgeFunction(d, c, fx, fy), eCA = o2 * edgeFunction(c, a, fx, fy),
                  eAD = o2 * diagonal;
      bool in1, in2;
      if (((eBD == 0.0f) | (eDA == 0.0f) | (eAB == 0.0f) | (eDC == 0.0f) | (eCA == 0.0f) |
           (eAD == 0.0f)) == 0) {
        // Off every edge (almost always, unless the grids coincide): no tie to break.
        in1 = live1 & (eBD > 0.0f) & (eDA > 0.0f) & (eAB > 0.0f);
        in2 = live2 & (eDC > 0.0f) & (eCA > 0.0f) & (eAD > 0.0f);
      } else {
        in1 = live1 & insideEdge(eBD, ownsEdge(b, d, o1)) & insideEdge(eDA, ownsEdge(d, a, o1)) &
              insideEdge(eAB, ownsEdge(a, b, o1));
        in2 = live2 & insideEdge(eDC, ownsEdge(d, c, o2)) & insideEdge(eCA, ownsEdge(c, a, o2)) &
              insideEdge(eAD, ownsEdge(a, d, o2));
      }
      if (!(in1 | in2)) continue;
      // The covering triangle (p, q, r) with the weights of its vertices.
      const Projected& q = in1 ? b : d;
      const Projected& r = in1 ? d : c;
      const float wp = in1 ? eBD : eDC, wq = in1 ? eDA : eCA, wr = in1 ? eAB : eAD;
      float z = (wp + wq + wr) / (wp * a.inverseZ + wq * q.inverseZ + wr * r.inverseZ);
      z = (wq == 0.0f) & (wr == 0.0f) ? a.z : z;
      z = (wr == 0.0f) & (wp == 0.0f) ? q.z : z;
      z = (wp == 0.0f) & (wq == 0.0f) ? r.z : z;
      if (z < row[x]) row[x] = z;
    }
  }
}

/// True when the quad's four raw depths lie on one surface: no step beyond the discontinuity
/// threshold at the nearest of them.
inline bool onOneSurface(float za, float zb, float zc, float zd, float jumpBase,
                         float jumpPerMetre) {
  const float zMin = std::min(std::min(za, zb), std::min(zc, zd));
  const float zMax = std::max(std::max(za, zb), std::max(zc, zd));
  return !(zMax - zMin > jumpBase + jumpPerMetre * zMin);
}

#if CV_SIMD128
/// The quads u in [0, returned) of the depth row pair (row, row + dw), four at a time, with the
/// result of rasteriseQuad(). Most quads hold one pixel centre or none when the colour grid is
/// about as fine as the depth grid or coarser, so a lane whose quad holds exactly one pixel centre
/// off every edge (or on vertex a) gets its depth here, with rasteriseQuad()'s operations in the
/// same order (bit-identical: no FMA, no reassociation); lanes with more pixel centres or a centre
/// on an edge are handed to rasteriseQuad() itself.
int rasteriseQuadsSimd(const Projected* row, int dw, const float* zTop, const float* zBottom,
                       float jumpBase, float jumpPerMetre, cv::Mat& zbuf, int y0, int y1) {
  using namespace cv;
  const v_float32x4 zero = v_setzero_f32(), one = v_setall_f32(1.0f),
                    minusOne = v_setall_f32(-1.0f),
                    infinity = v_setall_f32(std::numeric_limits<float>::infinity());
  const v_float32x4 base = v_setall_f32(jumpBase), perMetre = v_setall_f32(jumpPerMetre);
  const v_int32x4 xLo = v_setzero_s32(), xHi = v_setall_s32(zbuf.cols), yLo = v_setall_s32(y0),
                  yHi = v_setall_s32(y1), ones = v_setall_s32(1);
  alignas(16) int xs[4], ys[4];
  alignas(16) float depth[4];
  int u = 0;
  for (; u + 4 < dw; u += 4) {  // quads u .. u + 3 read vertices up to u + 4
    v_float32x4 au, av, az, ai, bu, bv, bz, bi, cu, cv, cz, ci, du, dv, dz, di;
    v_load_deinterleave(&row[u].u, au, av, az, ai);
    v_load_deinterleave(&row[u + 1].u, bu, bv, bz, bi);
    v_load_deinterleave(&row[u + dw].u, cu, cv, cz, ci);
    v_load_deinterleave(&row[u + dw + 1].u, du, dv, dz, di);
    const v_float32x4 mapped = (az > zero) & (bz > zero) & (cz > zero) & (dz > zero);
    if (!v_check_any(mapped)) continue;
    // onOneSurface() per lane (valid raw depths: min and max as in std::min / std::max).
    const v_float32x4 za = v_load(zTop + u), zb = v_load(zTop + u + 1);
    const v_float32x4 zc = v_load(zBottom + u), zd = v_load(zBottom + u + 1);
    const v_float32x4 zMin = v_min(v_min(za, zb), v_min(zc, zd));
    const v_float32x4 zMax = v_max(v_max(za, zb), v_max(zc, zd));
    const v_float32x4 active = mapped & ((zMax - zMin) <= (base + perMetre * zMin));
    // Pixel-centre range as in rasteriseQuad().
    const v_int32x4 x0 = v_max(xLo, v_ceil(v_min(v_min(au, bu), v_min(cu, du))));
    const v_int32x4 x1 = v_min(xHi, v_ceil(v_max(v_max(au, bu), v_max(cu, du))));
    const v_int32x4 yy0 = v_max(yLo, v_ceil(v_min(v_min(av, bv), v_min(cv, dv))));
    const v_int32x4 yy1 = v_min(yHi, v_ceil(v_max(v_max(av, bv), v_max(cv, dv))));
    const v_float32x4 some = active & v_reinterpret_as_f32((x0 < x1) & (yy0 < yy1));
    if (!v_check_any(some)) continue;
    const v_float32x4 single =
        some & v_reinterpret_as_f32(((x1 - x0) == ones) & ((yy1 - yy0) == ones));
    const v_float32x4 fx = v_cvt_f32(x0), fy = v_cvt_f32(yy0);
    const v_float32x4 vertex = single & (au == fx) & (av == fy);
    auto edge = [&fx, &fy](const v_float32x4& pu, const v_float32x4& pv, const v_float32x4& qu,
                           const v_float32x4& qv) {
      return (pu - fx) * (qv - fy) - (qu - fx) * (pv - fy);
    };
    const v_float32x4 area1 = (bu - au) * (dv - av) - (du - au) * (bv - av);
    const v_float32x4 area2 = (du - au) * (cv - av) - (cu - au) * (dv - av);
    const v_float32x4 positive1 = area1 >= zero, positive2 = area2 >= zero;
    const v_float32x4 o1 = v_select(positive1, one, minusOne),
                      o2 = v_select(positive2, one, minusOne);
    const v_float32x4 diagonal = edge(au, av, du, dv);
    const v_float32x4 eBD = o1 * edge(bu, bv, du, dv),
                      eDA = v_select(positive1, minusOne, one) * diagonal,
                      eAB = o1 * edge(au, av, bu, bv);
    const v_float32x4 eDC = o2 * edge(du, dv, cu, cv), eCA = o2 * edge(cu, cv, au, av),
                      eAD = o2 * diagonal;
    const v_float32x4 offEdges = (eBD != zero) & (eDA != zero) & (eAB != zero) & (eDC != zero) &
                                 (eCA != zero) & (eAD != zero);
    const v_float32x4 in1 = (area1 != zero) & (eBD > zero) & (eDA > zero) & (eAB > zero);
    const v_float32x4 in2 = (area2 != zero) & (eDC > zero) & (eCA > zero) & (eAD > zero);
    const v_float32x4 wp = v_select(in1, eBD, eDC), wq = v_select(in1, eDA, eCA),
                      wr = v_select(in1, eAB, eAD);
    const v_float32x4 qi = v_select(in1, bi, di), ri = v_select(in1, di, ci);
    const v_float32x4 z = (wp + wq + wr) / (wp * ai + wq * qi + wr * ri);
    const v_float32x4 value = v_select(vertex, az, v_select(in1 | in2, z, infinity));
    const v_float32x4 here = vertex | (single & offEdges);
    const int hereBits = v_signmask(here), someBits = v_signmask(some);
    v_store_aligned(xs, x0);
    v_store_aligned(ys, yy0);
    v_store_aligned(depth, value);
    for (int lane = 0; lane < 4; ++lane) {
      if ((hereBits >> lane) & 1) {
        float& target = zbuf.ptr<float>(ys[lane])[xs[lane]];
        if (depth[lane] < target) target = depth[lane];
      } else if ((someBits >> lane) & 1) {
        const Projected* q = row + u + lane;
        rasteriseQuad(q[0], q[1], q[dw], q[dw + 1], zbuf, y0, y1);
      }
    }
  }
  return u;
}
#endif

/// Rasterises the quads of the depth row pair (v, v + 1) into the z-buffer rows [y0, y1): those
/// whose four corners are mapped and lie on one surface.
void rasteriseQuadRow(const Projected* row, int dw, const float* zTop, const float* zBottom,
                      float jumpBase, float jumpPerMetre, cv::Mat& zbuf, int y0, int y1) {
  int u = 0;
#if CV_SIMD128
  u = rasteriseQuadsSimd(row, dw, zTop, zBottom, jumpBase, jumpPerMetre, zbuf, y0, y1);
#endif
  for (; u + 1 < dw; ++u) {
    const Projected &a = row[u], &b = row[u + 1], &c = row[u + dw], &d = row[u + dw + 1];
    if (a.z <= 0.0f || b.z <= 0.0f || c.z <= 0.0f || d.z <= 0.0f) continue;
    if (!onOneSurface(zTop[u], zTop[u + 1], zBottom[u], zBottom[u + 1], jumpBase, jumpPerMetre)) {
      continue;
    }
    rasteriseQuad(a, b, c, d, zbuf, y0, y1);
  }
}

/// Draws the nearest-pixel points of one depth row into the z-buffer rows [y0, y1) (pass 2 of
/// mapDepthToColor()): a point's depth, negated, replaces a quad's depth only where it lies in
/// front of it by more than the discontinuity threshold, and another point's where it is nearer.
void splatPointRow(const Projected* row, int dw, float jumpBase, float jumpPerMetre, cv::Mat& zbuf,
                   int y0, int y1) {
  const int cw = zbuf.cols;
  const float uHi = static_cast<float>(cw) - 0.5f;
  const float vLo = static_cast<float>(y0) - 0.5f, vHi = static_cast<float>(y1) - 0.5f;
  auto draw = [&](const Projected& p, int x, int y) {
    float& z = zbuf.ptr<float>(y)[x];
    if (z < 0.0f ? p.z < -z : p.z < z - (jumpBase + jumpPerMetre * p.z)) z = -p.z;
  };
  int u = 0;
#if CV_SIMD128
  {
    using namespace cv;
    const v_float32x4 zero = v_setzero_f32(), half = v_setall_f32(0.5f),
                      minusHalf = v_setall_f32(-0.5f), vuHi = v_setall_f32(uHi),
                      vvLo = v_setall_f32(vLo), vvHi = v_setall_f32(vHi);
    const v_int32x4 xLo = v_setzero_s32(), xHi = v_setall_s32(cw), yLo = v_setall_s32(y0),
                    yHi = v_setall_s32(y1);
    alignas(16) int xs[4], ys[4];
    for (; u + 4 <= dw; u += 4) {
      v_float32x4 pu, pv, pz, pi;
      v_load_deinterleave(&row[u].u, pu, pv, pz, pi);
      // The float test first: a far-off projection would overflow the integer conversion.
      const v_float32x4 inside =
          (pz > zero) & (pu >= minusHalf) & (pu < vuHi) & (pv >= vvLo) & (pv < vvHi);
      if (!v_check_any(inside)) continue;
      // roundToInt(): floor(x + 0.5), zero for lanes outside (their coordinates may be huge).
      const v_int32x4 x = v_floor(v_select(inside, pu, zero) + half);
      const v_int32x4 y = v_floor(v_select(inside, pv, zero) + half);
      const v_int32x4 ok =
          v_reinterpret_as_s32(inside) & (x >= xLo) & (x < xHi) & (y >= yLo) & (y < yHi);
      const int bits = v_signmask(ok);
      if (bits == 0) continue;
      v_store_aligned(xs, x);
      v_store_aligned(ys, y);
      for (int lane = 0; lane < 4; ++lane) {
        if ((bits >> lane) & 1) draw(row[u + lane], xs[lane], ys[lane]);
      }
    }
  }
#endif
  for (; u < dw; ++u) {
    const Projected& p = row[u];
    if (p.z <= 0.0f || !(p.u >= -0.5f && p.u < uHi && p.v >= vLo && p.v < vHi)) continue;
    const int x = roundToInt(p.u), y = roundToInt(p.v);
    if (x < 0 || x >= cw || y < y0 || y >= y1) continue;
    draw(p, x, y);
  }
}

/// Pass 3 for one colour row: finite z-buffer entries (quad depths, or point depths stored
/// negated) become their absolute value and kDepthMeasured; the others (+infinity) become 0 and
/// shadow, hole or outside. Written on the float bits (integer compares and selects, which GCC
/// vectorises; float compares in a select are not if-converted under -ftrapping-math): the
/// z-buffer holds no NaN and no -infinity, so `bits & 0x7fffffff` is |z| and the entry is finite
/// exactly when that is below the bits of +infinity.
void labelRow(float* z, const unsigned char* inShadow, const unsigned char* inFov, int n,
              unsigned char* label) {
  constexpr std::uint32_t kAbs = 0x7fffffffu, kInfinity = 0x7f800000u;
  for (int x = 0; x < n; ++x) {
    std::uint32_t bits;
    std::memcpy(&bits, z + x, sizeof bits);
    const std::uint32_t magnitude = bits & kAbs;
    const bool measured = magnitude < kInfinity;
    const std::uint32_t out = measured ? magnitude : 0u;
    std::memcpy(z + x, &out, sizeof out);
    const unsigned char shadow = inShadow[x], fov = inFov[x];  // loaded unconditionally
    const unsigned char outsideOrHole = fov ? kDepthHole : kDepthOutside;
    const unsigned char unmapped =
        shadow ? static_cast<unsigned char>(kDepthShadow) : outsideOrHole;
    label[x] = measured ? static_cast<unsigned char>(kDepthMeasured) : unmapped;
  }
}

/// Clips the segment p0 + t (p1 - p0), t in [0, 1], to the box [lo, hi] on both axes
/// (Liang and Barsky 1984); false when nothing is left.
bool clipSegment(float& u0, float& v0, float& u1, float& v1, float uLo, float uHi, float vLo,
                 float vHi) {
  const float du = u1 - u0, dv = v1 - v0;
  float t0 = 0.0f, t1 = 1.0f;
  const float p[4] = {-du, du, -dv, dv};
  const float q[4] = {u0 - uLo, uHi - u0, v0 - vLo, vHi - v0};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0.0f) {
      if (q[i] < 0.0f) return false;
      continue;
    }
    const float t = q[i] / p[i];
    if (p[i] < 0.0f) {
      t0 = std::max(t0, t);
    } else {
      t1 = std::min(t1, t);
    }
  }
  if (!(t0 <= t1)) return false;  // also catches NaN
  const float su = u0, sv = v0;
  u0 = su + t0 * du, v0 = sv + t0 * dv;
  u1 = su + t1 * du, v1 = sv + t1 * dv;
  return true;
}

/// Marks the pixels of the segment (u0, v0) - (u1, v1) (8-connected, thickened by `halfWidth`
/// pixels each side) in `mask` rows [y0, y1).
void drawSegment(float u0, float v0, float u1, float v1, int halfWidth, cv::Mat& mask, int y0,
                 int y1) {
  // Clipped to just beyond the image first: the ends of a segment may project far outside it (a
  // sample close to the colour camera's image plane), and the loop below is per pixel. The clip
  // box is the same for every stripe, so that every stripe walks the same pixels.
  const float margin = static_cast<float>(halfWidth) + 1.0f;
  if (!clipSegment(u0, v0, u1, v1, -margin, static_cast<float>(mask.cols) + margin, -margin,
                   static_cast<float>(mask.rows) + margin)) {
    return;
  }
  const float du = u1 - u0, dv = v1 - v0;
  const int steps = std::max(1, ceilToInt(std::max(std::abs(du), std::abs(dv))));
  for (int i = 0; i <= steps; ++i) {
    const float t = static_cast<float>(i) / static_cast<float>(steps);
    const int x = roundToInt(u0 + t * du);
    const int y = roundToInt(v0 + t * dv);
    for (int yy = std::max(y0, y - halfWidth); yy <= std::min(y1 - 1, y + halfWidth); ++yy) {
      unsigned char* row = mask.ptr<unsigned char>(yy);
      for (int xx = std::max(0, x - halfWidth); xx <= std::min(mask.cols - 1, x + halfWidth);
           ++xx) {
        row[xx] = 255;
      }
    }
  }
}

/// Scratch memory of mapDepthToColor, kept per calling thread between calls: allocating the
/// ~6 MB of a VGA frame afresh costs a page fault per 4 KiB, about a millisecond per call.
struct Workspace {
  std::vector<Projected> proj;
  std::vector<float> rowMinV, rowMaxV;  // v range of each depth row's projections
  std::vector<std::vector<Segment>> rowSegments;
  std::vector<cv::Vec4f> segments;  // colour pixel coordinates of both ends
  std::vector<float> depthSample;   // for medianValidDepth()
  cv::Mat shadow, fov;
};

Workspace& workspace() {
  thread_local Workspace work;
  return work;
}

/// The bits of `x` as a signed integer, and back.
inline std::int32_t floatBits(float x) {
  std::int32_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  return bits;
}
inline float bitsFloat(std::int32_t bits) {
  float x;
  std::memcpy(&x, &bits, sizeof x);
  return x;
}

/// Projects one depth row: `out[u]` is the colour-image position of depth pixel u at ray
/// (rayX[u], rayY[u], 1) * z[u], or all zero when the sample is invalid, not in front of the colour
/// camera or farther than kFarOutside outside the image. The arithmetic is that of
/// Projector::project() after the rigid transform, operation for operation, in a first loop over
/// every sample without any branch or select (GCC vectorises it; invalid samples give garbage or
/// NaN there, which is harmless without FP traps) and a second loop that masks, also vectorised.
/// Both are checked with -fopt-info-vec: a float compare feeding a select is not if-converted
/// under GCC's default -ftrapping-math, hence the two loops and the integer compares.
template <bool kDistorted>
void projectRow(const float* z, const double* rayX, const double* rayY, int n, const Projector& p,
                Projected* out) {
  const double r00 = p.r00, r01 = p.r01, r02 = p.r02, r10 = p.r10, r11 = p.r11, r12 = p.r12,
               r20 = p.r20, r21 = p.r21, r22 = p.r22, tx = p.tx, ty = p.ty, tz = p.tz;
  const double fx = p.fx, fy = p.fy, cx = p.cx, cy = p.cy;
  const std::array<double, 5> distortion = p.distortion;
  for (int u = 0; u < n; ++u) {
    const double zd = z[u];
    const double x = zd * rayX[u], y = zd * rayY[u];
    const double px = r00 * x + r01 * y + r02 * zd + tx;
    const double py = r10 * x + r11 * y + r12 * zd + ty;
    const double pz = r20 * x + r21 * y + r22 * zd + tz;
    const double inverseZ = 1.0 / pz;
    double xn = px * inverseZ, yn = py * inverseZ;
    if constexpr (kDistorted) distortNormalised(distortion, xn, yn);
    out[u] = {static_cast<float>(fx * xn + cx), static_cast<float>(fy * yn + cy),
              static_cast<float>(pz), static_cast<float>(inverseZ)};
  }
  // Masking on the float bits (integer compares and selects, which GCC vectorises): for a
  // non-negative float the bits order as the values do, NaN above +infinity, and a set sign bit
  // makes the signed integer negative. So validDepth(z) is 0 < bits(z) < bits(+inf),
  // z > kMinZ is bits(z) > bits(kMinZ) (z finite here whenever the depth is valid) and |u| < kFar
  // is (bits(u) & 0x7fffffff) < bits(kFar).
  const std::int32_t minZ = floatBits(static_cast<float>(kMinDepth));
  const std::int32_t far = floatBits(static_cast<float>(kFarOutside));
  constexpr std::int32_t kInfinity = 0x7f800000, kAbs = 0x7fffffff;
  for (int u = 0; u < n; ++u) {
    Projected& o = out[u];
    const std::int32_t pu = floatBits(o.u), pv = floatBits(o.v), pz = floatBits(o.z),
                       pi = floatBits(o.inverseZ), depth = floatBits(z[u]);
    const bool keep =
        (depth > 0) & (depth < kInfinity) & (pz > minZ) & ((pu & kAbs) < far) & ((pv & kAbs) < far);
    o = {bitsFloat(keep ? pu : 0), bitsFloat(keep ? pv : 0), bitsFloat(keep ? pz : 0),
         bitsFloat(keep ? pi : 0)};
  }
}

#if CV_SIMD128
/// True when the four depth pixels u .. u + 3 of a row, the pixel before them and the four above
/// them are all valid and no two horizontal or vertical neighbours among them form a jump: then
/// none of the four ends a shadow segment (the common case, tested four pixels at a time).
inline bool quietBlock(const float* zRow, const float* zAbove, int u, float jumpBase,
                       float jumpPerMetre) {
  using namespace cv;
  const v_float32x4 zero = v_setzero_f32(),
                    largest = v_setall_f32(std::numeric_limits<float>::max());
  const v_float32x4 base = v_setall_f32(jumpBase), perMetre = v_setall_f32(jumpPerMetre);
  const v_float32x4 z = v_load(zRow + u), left = v_load(zRow + u - 1), up = v_load(zAbove + u);
  auto valid = [&](const v_float32x4& x) { return (x > zero) & (x <= largest); };
  // isJump() per lane on valid depths.
  auto jump = [&](const v_float32x4& a, const v_float32x4& b) {
    return v_abs(a - b) > base + perMetre * v_min(a, b);
  };
  const v_float32x4 quiet = valid(z) & valid(left) & valid(up);
  if (!v_check_all(quiet)) return false;
  return !v_check_any(jump(left, z) | jump(up, z));
}
#endif

/// Pass 1 for depth rows [rows.start, rows.end): projections, the v range of each row's
/// projections and the shadow segments ending in the row.
template <bool kDistorted>
void projectRows(const cv::Range& rows, const cv::Mat& depth, const RayTable& rays,
                 const Projector& projector, const DepthMappingOptions& options,
                 std::vector<Projected>& proj, std::vector<float>& rowMinV,
                 std::vector<float>& rowMaxV, std::vector<std::vector<Segment>>& rowSegments) {
  const int dw = depth.cols;
  const float jumpBase = options.shadowJumpBase, jumpPerMetre = options.shadowJumpPerMetre;
  // A step between two depth samples is a discontinuity when it exceeds the threshold at the
  // nearer one (the depth-dependent threshold of docs/design.md section 4, as in PEAC: Feng et al.,
  // ICRA 2014).
  auto isJump = [jumpBase, jumpPerMetre](float za, float zb) {
    return std::abs(za - zb) > jumpBase + jumpPerMetre * std::min(za, zb);
  };
  for (int v = rows.start; v < rows.end; ++v) {
    const float* zRow = depth.ptr<float>(v);
    const std::size_t rowOffset = static_cast<std::size_t>(v) * dw;
    Projected* out = proj.data() + rowOffset;
    projectRow<kDistorted>(zRow, rays.x.data() + rowOffset, rays.y.data() + rowOffset, dw,
                           projector, out);
    float minV = std::numeric_limits<float>::infinity(), maxV = -minV;
    for (int u = 0; u < dw; ++u) {
      const bool mapped = out[u].z > 0.0f;
      minV = std::min(minV, mapped ? out[u].v : minV);
      maxV = std::max(maxV, mapped ? out[u].v : maxV);
    }
    rowMinV[v] = minV;
    rowMaxV[v] = maxV;

    // Discontinuities between direct neighbours, or across a short run of invalid pixels (the
    // sensor's own shadow), to the left and upwards of each valid sample. Raw depth only, so that
    // rows above need not be projected yet.
    std::vector<Segment>& segments = rowSegments[v];
    const int rowStart = v * dw;
    const float* zAbove = v > 0 ? depth.ptr<float>(v - 1) : nullptr;
    int last = -1;
    for (int u = 0; u < dw; ++u) {
#if CV_SIMD128
      if (zAbove && last == u - 1 && u + 4 <= dw && u >= 1 &&
          quietBlock(zRow, zAbove, u, jumpBase, jumpPerMetre)) {
        last = u + 3;
        u += 3;
        continue;
      }
#endif
      const float z = zRow[u];
      if (!validDepth(z)) continue;
      if (last >= 0 && u - last <= kMaxShadowGap + 1 && isJump(zRow[last], z)) {
        segments.push_back({rowStart + last, rowStart + u});
      }
      last = u;
      if (!zAbove) continue;
      if (validDepth(zAbove[u])) {  // the common case: the pixel above is valid
        if (isJump(zAbove[u], z)) segments.push_back({rowStart - dw + u, rowStart + u});
        continue;
      }
      for (int k = 2; k <= kMaxShadowGap + 1 && v - k >= 0; ++k) {
        const float above = depth.ptr<float>(v - k)[u];
        if (!validDepth(above)) continue;
        if (isJump(above, z)) segments.push_back({rowStart - k * dw + u, rowStart + u});
        break;
      }
    }
  }
}

}  // namespace

MappedDepth mapDepthToColor(const cv::Mat& depth, const CameraIntrinsics& depthIntrinsics,
                            const CameraIntrinsics& colorIntrinsics,
                            const RigidTransform& depthToColor,
                            const DepthMappingOptions& options) {
  options.validate();
  checkInput(depth, depthIntrinsics, colorIntrinsics, depthToColor);

  const int dw = depth.cols, dh = depth.rows;
  const int cw = colorIntrinsics.width, ch = colorIntrinsics.height;
  const Projector projector(depthToColor, colorIntrinsics);
  const std::shared_ptr<const RayTable> rays = rayTable(depthIntrinsics);
  const std::size_t count = static_cast<std::size_t>(dw) * dh;
  const float jumpBase = options.shadowJumpBase, jumpPerMetre = options.shadowJumpPerMetre;

  // Pass 1.
  Workspace& work = workspace();
  std::vector<Projected>& proj = work.proj;
  proj.resize(count);  // every element is written below
  std::vector<float>&rowMinV = work.rowMinV, &rowMaxV = work.rowMaxV;
  rowMinV.resize(dh);  // every element is written below
  rowMaxV.resize(dh);
  std::vector<std::vector<Segment>>& rowSegments = work.rowSegments;
  rowSegments.resize(dh);
  for (auto& list : rowSegments) list.clear();
  cv::parallel_for_(cv::Range(0, dh), [&](const cv::Range& rows) {
    if (projector.distorted) {
      projectRows<true>(rows, depth, *rays, projector, options, proj, rowMinV, rowMaxV,
                        rowSegments);
    } else {
      projectRows<false>(rows, depth, *rays, projector, options, proj, rowMinV, rowMaxV,
                         rowSegments);
    }
  });
  // Each segment as the colour pixel coordinates of its two ends, when both were mapped.
  std::vector<cv::Vec4f>& segments = work.segments;
  segments.clear();
  for (const auto& list : rowSegments) {
    for (const Segment& s : list) {
      const Projected &a = proj[static_cast<std::size_t>(s.from)],
                      &b = proj[static_cast<std::size_t>(s.to)];
      if (a.z > 0.0f && b.z > 0.0f) segments.emplace_back(a.u, a.v, b.u, b.v);
    }
  }
  // A colour pixel spans 1 / scale depth pixels; when the colour grid is finer, the shadow
  // segments of neighbouring depth rows lie `scale` pixels apart and are thickened to meet.
  const double scale =
      std::max(colorIntrinsics.fx / depthIntrinsics.fx, colorIntrinsics.fy / depthIntrinsics.fy);
  const int halfWidth = scale > 1.0 ? static_cast<int>(std::ceil((scale - 1.0) / 2.0)) : 0;

  // Pass 2, per stripe of colour rows, visiting the depth rows whose projections reach it:
  //  - quads (with options.splat) at their interpolated depth;
  //  - then nearest-pixel points (all that is drawn without splatting): with splatting they
  //    cover the samples of isolated pixels, thin structures and the outer rim of each surface.
  //    A point carries the depth of its own position, not of the pixel centre it rounds to, so
  //    it does not compete with a quad of its own surface (a slanted quad's interpolated depth is
  //    the exact one there); it replaces a quad's depth only when it lies in front of it by more
  //    than the discontinuity threshold (a nearer surface's rim over a farther one). Point depths
  //    are stored negated until pass 3 to tell them from quad depths. The result does not depend
  //    on the order of the points: the nearest point wins wherever it beats the quad;
  //  - then the shadow segments.
  MappedDepth result;
  result.depth.create(ch, cw, CV_32FC1);
  result.depth.setTo(cv::Scalar(std::numeric_limits<float>::infinity()));
  cv::Mat& shadow = work.shadow;
  shadow.create(ch, cw, CV_8UC1);
  shadow.setTo(cv::Scalar(0));
  // One stripe per call on one thread: every stripe visits the depth rows reaching into it, so
  // rows straddling a stripe boundary would be walked twice for nothing.
  const int threads = cv::getNumThreads();
  const int stripes = threads <= 1 ? 1 : std::max(1, std::min(ch / 16, 4 * threads));
  cv::parallel_for_(cv::Range(0, stripes), [&](const cv::Range& range) {
    for (int stripe = range.start; stripe < range.end; ++stripe) {
      const int y0 = stripe * ch / stripes, y1 = (stripe + 1) * ch / stripes;
      const float lo = static_cast<float>(y0) - 0.5f, hi = static_cast<float>(y1) - 0.5f;
      if (options.splat) {
        for (int v = 0; v + 1 < dh; ++v) {
          if (std::max(rowMaxV[v], rowMaxV[v + 1]) < lo ||
              std::min(rowMinV[v], rowMinV[v + 1]) > hi) {
            continue;
          }
          // Quads from the pixel centre (u, v) to (u + 1, v + 1).
          rasteriseQuadRow(proj.data() + static_cast<std::size_t>(v) * dw, dw, depth.ptr<float>(v),
                           depth.ptr<float>(v + 1), jumpBase, jumpPerMetre, result.depth, y0, y1);
        }
      }
      for (int v = 0; v < dh; ++v) {
        if (rowMaxV[v] < lo || rowMinV[v] >= hi) continue;
        splatPointRow(proj.data() + static_cast<std::size_t>(v) * dw, dw, jumpBase, jumpPerMetre,
                      result.depth, y0, y1);
      }
      for (const cv::Vec4f& s : segments) {
        if (std::max(s[1], s[3]) + halfWidth < lo || std::min(s[1], s[3]) - halfWidth >= hi) {
          continue;
        }
        drawSegment(s[0], s[1], s[2], s[3], halfWidth, shadow, y0, y1);
      }
    }
  });

  // Pass 3: labels. Shadow evidence (a segment between two mapped samples) wins over the
  // approximate field-of-view outline.
  cv::Mat& fov = work.fov;
  fieldOfViewMask(*rays, colorIntrinsics, depthToColor, projector,
                  medianValidDepth(depth, work.depthSample), fov);
  result.label.create(ch, cw, CV_8UC1);
  cv::parallel_for_(cv::Range(0, ch), [&](const cv::Range& range) {
    for (int y = range.start; y < range.end; ++y) {
      float* z = result.depth.ptr<float>(y);
      unsigned char* label = result.label.ptr<unsigned char>(y);
      const unsigned char* inShadow = shadow.ptr<unsigned char>(y);
      const unsigned char* inFov = fov.ptr<unsigned char>(y);
      labelRow(z, inShadow, inFov, cw, label);
    }
  });
  return result;
}

cv::Rect commonFieldOfView(const cv::Mat& label, double minCoverage) {
  if (!(minCoverage >= 0.0 && minCoverage <= 1.0)) {
    std::ostringstream s;
    s << "commonFieldOfView: minCoverage = " << minCoverage << " (expected within [0, 1])";
    throw PreconditionError(s.str());
  }
  requireImage(label, CV_8UC1, "commonFieldOfView", "the DepthLabel image");
  constexpr int kMinSide = 16;
  const int w = label.cols, h = label.rows;
  const cv::Mat inFov = (label != kDepthOutside) / 255;
  cv::Mat sums;  // (w + 1) x (h + 1) integral image: the count of any rectangle in O(1)
  cv::integral(inFov, sums, CV_32S);
  auto countIn = [&sums](int x0, int y0, int x1, int y1) {  // half-open [x0, x1) x [y0, y1)
    return sums.at<int>(y1, x1) - sums.at<int>(y0, x1) - sums.at<int>(y1, x0) +
           sums.at<int>(y0, x0);
  };
  // Exhaustive over the two margins (w/2 x h/2 candidates, well under a millisecond at VGA):
  // coverage is not monotonic in the margins, so no shortcut search is exact. Largest area wins;
  // on equal area the higher coverage, then the smaller vertical margin.
  cv::Rect best;
  long long bestArea = 0;
  double bestCoverage = -1.0;
  for (int my = 0; h - 2 * my >= kMinSide; ++my) {
    const int rh = h - 2 * my;
    for (int mx = 0; w - 2 * mx >= kMinSide; ++mx) {
      const int rw = w - 2 * mx;
      const long long area = static_cast<long long>(rw) * rh;
      if (area < bestArea) break;  // the area only shrinks as mx grows
      const double coverage =
          static_cast<double>(countIn(mx, my, mx + rw, my + rh)) / static_cast<double>(area);
      if (coverage < minCoverage) continue;
      if (area > bestArea || coverage > bestCoverage) {
        best = cv::Rect(mx, my, rw, rh);
        bestArea = area;
        bestCoverage = coverage;
      }
    }
  }
  if (bestArea == 0) {
    std::ostringstream s;
    s << "commonFieldOfView: no rectangle of at least " << kMinSide << " x " << kMinSide
      << " pixels centred in the " << w << " x " << h << " label image has " << minCoverage
      << " of its pixels in the depth field of view";
    throw InputError(s.str());
  }
  return best;
}

}  // namespace geomr
