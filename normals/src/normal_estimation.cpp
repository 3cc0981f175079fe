#include "geomr/normals/normal_estimation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "normal_detail.hpp"

namespace geomr {

namespace detail {

void checkNormalInput(const cv::Mat& depth, const CameraIntrinsics& k, const char* who) {
  const std::string w(who);
  requireImage(depth, CV_32FC1, w, "the depth (metres)");
  k.validate(w + " intrinsics");
  requireImage(depth, CV_32FC1, cv::Size(k.width, k.height), w,
               "the depth (metres, of the intrinsics' size)");
  if (k.hasDistortion()) {
    throw PreconditionError(w +
                            ": intrinsics with distortion; undistort the depth first (e.g. "
                            "DepthConditioner) and pass undistorted intrinsics");
  }
}

}  // namespace detail

void NormalEstimationOptions::validate() const {
  if (method != NormalMethod::CentralDifference && method != NormalMethod::LeastSquares) {
    throw PreconditionError("NormalEstimationOptions: unknown method");
  }
  if (radius < 1 || radius > 15) {
    throw PreconditionError("NormalEstimationOptions: radius " + std::to_string(radius) +
                            " (expected 1..15 pixels)");
  }
  if (smoothing < 0 || smoothing > 15) {
    throw PreconditionError("NormalEstimationOptions: smoothing " + std::to_string(smoothing) +
                            " (expected 0..15 pixels)");
  }
  if (!std::isfinite(jumpBase) || jumpBase <= 0.0f) {
    throw PreconditionError("NormalEstimationOptions: jumpBase " + std::to_string(jumpBase) +
                            " (expected finite and > 0 metres)");
  }
  if (!std::isfinite(jumpPerMetre) || jumpPerMetre < 0.0f) {
    throw PreconditionError("NormalEstimationOptions: jumpPerMetre " +
                            std::to_string(jumpPerMetre) + " (expected finite and >= 0)");
  }
}

namespace {

inline bool validDepth(float z) { return z > 0.0f && z < std::numeric_limits<float>::infinity(); }

/// Back-projection factors: x = xs[u] * z, y = ys[v] * z (pinhole, no distortion).
struct Rays {
  std::vector<float> xs, ys;
  explicit Rays(const CameraIntrinsics& k) : xs(k.width), ys(k.height) {
    for (int u = 0; u < k.width; ++u) xs[u] = static_cast<float>((u - k.cx) / k.fx);
    for (int v = 0; v < k.height; ++v) ys[v] = static_cast<float>((v - k.cy) / k.fy);
  }
};

/// Writes n normalised and oriented towards the camera (dot(n, p) < 0), or zeros when n is
/// degenerate.
inline void storeNormal(cv::Vec3f& out, float nx, float ny, float nz, float px, float py,
                        float pz) {
  const float len2 = nx * nx + ny * ny + nz * nz;
  if (!(len2 > 0.0f) || !std::isfinite(len2)) {
    out = cv::Vec3f(0.0f, 0.0f, 0.0f);
    return;
  }
  float s = 1.0f / std::sqrt(len2);
  if (nx * px + ny * py + nz * pz > 0.0f) s = -s;
  out = cv::Vec3f(nx * s, ny * s, nz * s);
}

/// Unit eigenvector of the smallest eigenvalue of a symmetric 3 x 3 covariance (xx, xy, xz, yy,
/// yz, zz): the normal of the window's least-squares plane. Power iteration on the adjugate, whose
/// eigenvalues l2 l3 >= l1 l3 >= l1 l2 (for l1 <= l2 <= l3) make c's smallest eigenvector the
/// dominant one, converging by l1 / l2 per step; no trigonometry, unlike a closed-form
/// eigensolver (which took 70 % of the time). False when l2 is negligible against l3 (collinear
/// points: no plane).
bool smallestEigenvector(const double c[6], double n[3]) {
  const double xx = c[0], xy = c[1], xz = c[2], yy = c[3], yz = c[4], zz = c[5];
  const double a[3][3] = {{yy * zz - yz * yz, xz * yz - xy * zz, xy * yz - xz * yy},
                          {xz * yz - xy * zz, xx * zz - xz * xz, xy * xz - xx * yz},
                          {xy * yz - xz * yy, xy * xz - xx * yz, xx * yy - xy * xy}};
  // Start from the adjugate's longest column (already one step of the iteration).
  int best = 0;
  double bestNorm = -1.0;
  for (int j = 0; j < 3; ++j) {
    const double norm = a[0][j] * a[0][j] + a[1][j] * a[1][j] + a[2][j] * a[2][j];
    if (norm > bestNorm) bestNorm = norm, best = j;
  }
  const double trace = xx + yy + zz;
  // |adj column| ~ l2 l3 and trace ~ l3: l2 > 1e-6 l3 as with an explicit eigensolver.
  if (!(trace > 0.0) || !(std::sqrt(bestNorm) > 1e-6 * trace * trace)) return false;
  // Iterate without normalising each step (a square root and divisions per step were most of the
  // cost): scaled by 1 / trace^2 the adjugate's eigenvalues are at most 1, so eight steps shrink
  // v by at most (l2 / l3)^8 and a single renormalisation halfway keeps it far from underflow.
  const double scale = 1.0 / (trace * trace);
  double v[3] = {a[0][best] * scale, a[1][best] * scale, a[2][best] * scale};
  for (int it = 0; it < 8; ++it) {
    const double w0 = a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2];
    const double w1 = a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2];
    const double w2 = a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2];
    v[0] = w0 * scale, v[1] = w1 * scale, v[2] = w2 * scale;
    if (it == 3) {
      const double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      if (!(len > 0.0)) return false;
      v[0] /= len, v[1] /= len, v[2] /= len;
    }
  }
  const double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (!(len > 0.0)) return false;
  n[0] = v[0] / len, n[1] = v[1] / len, n[2] = v[2] / len;
  return true;
}

void leastSquaresRows(const cv::Mat& depth, const Rays& rays, const NormalEstimationOptions& o,
                      cv::Mat& normals, int v0, int v1) {
  const int w = depth.cols, h = depth.rows, r = o.radius;
  for (int v = v0; v < v1; ++v) {
    const float* d0 = depth.ptr<float>(v);
    cv::Vec3f* out = normals.ptr<cv::Vec3f>(v);
    const int va = std::max(0, v - r), vb = std::min(h - 1, v + r);
    for (int u = 0; u < w; ++u) {
      const float zc = d0[u];
      out[u] = cv::Vec3f(0.0f, 0.0f, 0.0f);
      if (!validDepth(zc)) continue;
      const float thr = o.jumpBase + o.jumpPerMetre * zc;
      const double pcx = double(rays.xs[u]) * zc, pcy = double(rays.ys[v]) * zc, pcz = zc;
      const int ua = std::max(0, u - r), ub = std::min(w - 1, u + r);
      // Moments of q - p (centred on p for precision), double accumulators.
      double n = 0, sx = 0, sy = 0, sz = 0, sxx = 0, sxy = 0, sxz = 0, syy = 0, syz = 0, szz = 0;
      for (int y = va; y <= vb; ++y) {
        const float* dy = depth.ptr<float>(y);
        const double ry = rays.ys[y];
        for (int x = ua; x <= ub; ++x) {
          const float zq = dy[x];
          if (!validDepth(zq) || std::abs(zq - zc) > thr) continue;
          const double qx = double(rays.xs[x]) * zq - pcx, qy = ry * zq - pcy, qz = zq - pcz;
          n += 1;
          sx += qx, sy += qy, sz += qz;
          sxx += qx * qx, sxy += qx * qy, sxz += qx * qz;
          syy += qy * qy, syz += qy * qz, szz += qz * qz;
        }
      }
      if (n < 3) continue;
      const double mx = sx / n, my = sy / n, mz = sz / n;
      const double cov[6] = {sxx / n - mx * mx, sxy / n - mx * my, sxz / n - mx * mz,
                             syy / n - my * my, syz / n - my * mz, szz / n - mz * mz};
      double nrm[3];
      // Collinear (or single-point) windows define no plane.
      if (!smallestEigenvector(cov, nrm)) continue;
      storeNormal(out[u], float(nrm[0]), float(nrm[1]), float(nrm[2]), float(pcx), float(pcy), zc);
    }
  }
}

/// Rows [v0, v1) of the normals by central differences of `points` (x, y, z planes, CV_32FC1,
/// z = 0 where invalid): the cross product of the vertical and horizontal differences of the
/// points `radius` pixels apart, one-sided where a side is gated.
void differenceRows(const detail::PointPlanes& points, const NormalEstimationOptions& o,
                    cv::Mat& normals, int v0, int v1) {
  using namespace detail::lanes;
  const int w = points.z.cols, h = points.z.rows, r = o.radius;
  const float scale = static_cast<float>(r), base = o.jumpBase, perMetre = o.jumpPerMetre;
  for (int v = v0; v < v1; ++v) {
    // Rows above and below; the centre row stands in (gated off) where they are outside.
    const bool hasUp = v - r >= 0, hasDown = v + r < h;
    const int vm = hasUp ? v - r : v, vp = hasDown ? v + r : v;
    const float *x0 = points.x.ptr<float>(v), *y0 = points.y.ptr<float>(v),
                *z0 = points.z.ptr<float>(v);
    const float *xm = points.x.ptr<float>(vm), *ym = points.y.ptr<float>(vm),
                *zm = points.z.ptr<float>(vm);
    const float *xp = points.x.ptr<float>(vp), *yp = points.y.ptr<float>(vp),
                *zp = points.z.ptr<float>(vp);
    float* out = normals.ptr<float>(v);
    // Pixels [u, u + lanes); `hasLeft` / `hasRight`: the columns r pixels to that side exist.
    const auto pixels = [&](auto lane, int u, bool hasLeft, bool hasRight) {
      using T = decltype(lane);
      const int ul = hasLeft ? u - r : u, ur = hasRight ? u + r : u;
      const T cx = load<T>(x0 + u), cy = load<T>(y0 + u), cz = load<T>(z0 + u);
      const T zero = splat<T>(0.0f);
      const T thr = (splat<T>(base) + splat<T>(perMetre) * cz) * splat<T>(scale);
      const auto linked = [&](const T& qz) { return (qz > zero) & (abs(qz - cz) <= thr); };
      const T lx = load<T>(x0 + ul), ly = load<T>(y0 + ul), lz = load<T>(z0 + ul);
      const T rx = load<T>(x0 + ur), ry = load<T>(y0 + ur), rz = load<T>(z0 + ur);
      const T ux = load<T>(xm + u), uy = load<T>(ym + u), uz = load<T>(zm + u);
      const T dx = load<T>(xp + u), dy = load<T>(yp + u), dz = load<T>(zp + u);
      const auto left = both(hasLeft, linked(lz)), right = both(hasRight, linked(rz));
      const auto up = both(hasUp, linked(uz)), down = both(hasDown, linked(dz));
      // Horizontal difference a = P(u+r) - P(u-r), vertical b = P(v+r) - P(v-r).
      const T ax = select(right, rx, cx) - select(left, lx, cx);
      const T ay = select(right, ry, cy) - select(left, ly, cy);
      const T az = select(right, rz, cz) - select(left, lz, cz);
      const T bx = select(down, dx, cx) - select(up, ux, cx);
      const T by = select(down, dy, cy) - select(up, uy, cy);
      const T bz = select(down, dz, cz) - select(up, uz, cz);
      // n = b x a points towards the camera for a surface seen from it (u right, v down);
      // normalised and oriented towards the camera (dot(n, p) < 0), zero where degenerate.
      const T nx = by * az - bz * ay, ny = bz * ax - bx * az, nz = bx * ay - by * ax;
      const T len2 = nx * nx + ny * ny + nz * nz;
      const auto ok = (cz > zero) & (left | right) & (up | down) & (len2 > zero) &
                      (len2 < splat<T>(std::numeric_limits<float>::infinity()));
      const T s = splat<T>(1.0f) / sqrt(len2);
      const T so = select(nx * cx + ny * cy + nz * cz > zero, zero - s, s);
      store3(out + 3 * u, select(ok, nx * so, zero), select(ok, ny * so, zero),
             select(ok, nz * so, zero));
    };
    const int interior0 = std::min(r, w), interior1 = std::max(interior0, w - r);
    for (int u = 0; u < interior0; ++u) pixels(0.0f, u, false, u + r < w);
    forColumns(interior0, interior1, [&](auto lane, int u) { pixels(lane, u, true, true); });
    for (int u = interior1; u < w; ++u) pixels(0.0f, u, u - r >= 0, false);
  }
}

/// Rows [v0, v1) of the back-projected points, CV_32FC4 (x, y, z, 1), zeros where invalid.
void pointRows(const cv::Mat& depth, const Rays& rays, cv::Mat& points, int v0, int v1);

/// Validity of depth lanes: positive and finite (NaN fails both tests).
template <typename T>
auto validLanes(const T& z) {
  using namespace detail::lanes;
  return (z > splat<T>(0.0f)) & (z < splat<T>(std::numeric_limits<float>::infinity()));
}

void pointRows(const cv::Mat& depth, const Rays& rays, cv::Mat& points, int v0, int v1) {
  using namespace detail::lanes;
  for (int v = v0; v < v1; ++v) {
    const float* d = depth.ptr<float>(v);
    float* p = points.ptr<float>(v);
    forColumns(0, depth.cols, [&](auto lane, int u) {
      using T = decltype(lane);
      const T z = load<T>(d + u), zero = splat<T>(0.0f);
      const auto valid = validLanes(z);
      store4(p + 4 * u, select(valid, load<T>(rays.xs.data() + u) * z, zero),
             select(valid, splat<T>(rays.ys[v]) * z, zero), select(valid, z, zero),
             select(valid, splat<T>(1.0f), zero));
    });
  }
}

/// Rows [v0, v1) of the point planes of differenceRows(): per pixel the mean of the valid points
/// of its window (`sums` of pointRows(): x, y, z, count), or its own point near depth
/// edges, where the window mean departs from the centre by more than the jump threshold; zeros
/// where invalid.
void meanPointRows(const cv::Mat& depth, const Rays& rays, const cv::Mat& sums,
                   const NormalEstimationOptions& o, detail::PointPlanes& out, int v0, int v1) {
  using namespace detail::lanes;
  for (int v = v0; v < v1; ++v) {
    const float* d = depth.ptr<float>(v);
    const float* s = sums.ptr<float>(v);
    float *x = out.x.ptr<float>(v), *y = out.y.ptr<float>(v), *z = out.z.ptr<float>(v);
    forColumns(0, depth.cols, [&](auto lane, int u) {
      using T = decltype(lane);
      T sx, sy, sz, count;
      load4(s + 4 * u, sx, sy, sz, count);
      const T zc = load<T>(d + u), zero = splat<T>(0.0f);
      // The pixel's own point (as pointRows() stores it where valid).
      const T px = load<T>(rays.xs.data() + u) * zc, py = splat<T>(rays.ys[v]) * zc, pz = zc;
      const auto valid = validLanes(zc);
      const T inv = splat<T>(1.0f) / count;
      const T meanZ = sz * inv;
      const auto mean = abs(meanZ - zc) <= splat<T>(o.jumpBase) + splat<T>(o.jumpPerMetre) * zc;
      store(x + u, select(valid, select(mean, sx * inv, px), zero));
      store(y + u, select(valid, select(mean, sy * inv, py), zero));
      store(z + u, select(valid, select(mean, meanZ, pz), zero));
    });
  }
}

/// The point planes of differenceRows() without smoothing: the back-projected points.
void ownPointRows(const cv::Mat& depth, const Rays& rays, detail::PointPlanes& out, int v0,
                  int v1) {
  using namespace detail::lanes;
  for (int v = v0; v < v1; ++v) {
    const float* d = depth.ptr<float>(v);
    float *x = out.x.ptr<float>(v), *y = out.y.ptr<float>(v), *z = out.z.ptr<float>(v);
    forColumns(0, depth.cols, [&](auto lane, int u) {
      using T = decltype(lane);
      const T zc = load<T>(d + u), zero = splat<T>(0.0f);
      const auto valid = validLanes(zc);
      store(x + u, select(valid, load<T>(rays.xs.data() + u) * zc, zero));
      store(y + u, select(valid, splat<T>(rays.ys[v]) * zc, zero));
      store(z + u, select(valid, zc, zero));
    });
  }
}

/// cv::parallel_for_ over the rows of an image of `rows` rows.
template <typename Body>
void forRows(int rows, const Body& body) {
  cv::parallel_for_(cv::Range(0, rows), [&](const cv::Range& r) { body(r.start, r.end); });
}

}  // namespace

namespace detail {

void estimateNormals(const cv::Mat& depth, const CameraIntrinsics& k,
                     const NormalEstimationOptions& options, NormalScratch& scratch,
                     cv::Mat& normals) {
  checkNormalInput(depth, k, "estimateNormals");
  options.validate();
  const Rays rays(k);
  normals.create(depth.size(), CV_32FC3);
  if (options.method == NormalMethod::LeastSquares) {
    forRows(depth.rows,
            [&](int v0, int v1) { leastSquaresRows(depth, rays, options, normals, v0, v1); });
    return;
  }
  PointPlanes& planes = scratch.planes;
  planes.x.create(depth.size(), CV_32FC1);
  planes.y.create(depth.size(), CV_32FC1);
  planes.z.create(depth.size(), CV_32FC1);
  if (options.smoothing > 0) {
    scratch.points.create(depth.size(), CV_32FC4);
    forRows(depth.rows, [&](int v0, int v1) { pointRows(depth, rays, scratch.points, v0, v1); });
    const int size = 2 * options.smoothing + 1;
    cv::boxFilter(scratch.points, scratch.sums, CV_32F, cv::Size(size, size), cv::Point(-1, -1),
                  false, cv::BORDER_CONSTANT);
    forRows(depth.rows, [&](int v0, int v1) {
      meanPointRows(depth, rays, scratch.sums, options, planes, v0, v1);
    });
  } else {
    forRows(depth.rows, [&](int v0, int v1) { ownPointRows(depth, rays, planes, v0, v1); });
  }
  forRows(depth.rows, [&](int v0, int v1) { differenceRows(planes, options, normals, v0, v1); });
}

}  // namespace detail

cv::Mat estimateNormals(const cv::Mat& depth, const CameraIntrinsics& k,
                        const NormalEstimationOptions& options) {
  detail::NormalScratch scratch;
  cv::Mat normals;
  detail::estimateNormals(depth, k, options, scratch, normals);
  return normals;
}

cv::Mat depthEdgeMask(const cv::Mat& depth, const NormalEstimationOptions& options, int radius) {
  requireImage(depth, CV_32FC1, "depthEdgeMask", "the depth (metres)");
  options.validate();
  if (radius < 0) throw PreconditionError("depthEdgeMask: radius must be >= 0");
  // Per row, as 0 / 1 floats: jumps to the right neighbour (shifted by one: jumps[u] is the jump
  // between u - 1 and u, 0 at the ends) and to the pixel below (`above`: the previous row's).
  using namespace detail::lanes;
  const int w = depth.cols, h = depth.rows;
  std::vector<float> jumps(w + 1, 0.0f), below(w), above(w, 0.0f), mark(w);
  const auto jump = [&](const auto& a, const auto& b) {
    using T = std::decay_t<decltype(a)>;
    const auto va = validLanes(a), vb = validLanes(b);
    const T smaller = select(a < b, a, b);
    const auto differ =
        abs(a - b) > splat<T>(options.jumpBase) + splat<T>(options.jumpPerMetre) * smaller;
    // Valid next to invalid, or both valid and differing.
    return select((va ^ vb) | (va & vb & differ), splat<T>(1.0f), splat<T>(0.0f));
  };
  cv::Mat edges(depth.size(), CV_8UC1);
  for (int v = 0; v < h; ++v) {
    const float* d = depth.ptr<float>(v);
    const float* next = v + 1 < h ? depth.ptr<float>(v + 1) : d;
    forColumns(0, w - 1, [&](auto lane, int u) {
      using T = decltype(lane);
      store(jumps.data() + u + 1, jump(load<T>(d + u), load<T>(d + u + 1)));
    });
    forColumns(0, w, [&](auto lane, int u) {
      using T = decltype(lane);
      store(below.data() + u, v + 1 < h ? jump(load<T>(d + u), load<T>(next + u)) : splat<T>(0.0f));
    });
    // A pixel is marked by a jump to any of its four neighbours.
    forColumns(0, w, [&](auto lane, int u) {
      using T = decltype(lane);
      const T any = load<T>(jumps.data() + u) + load<T>(jumps.data() + u + 1) +
                    load<T>(below.data() + u) + load<T>(above.data() + u);
      store(mark.data() + u, select(any > splat<T>(0.0f), splat<T>(255.0f), splat<T>(0.0f)));
    });
    cv::Mat(1, w, CV_32FC1, mark.data()).convertTo(edges.row(v), CV_8U);
    std::swap(above, below);
  }
  if (radius > 0) {
    cv::dilate(edges, edges,
               cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * radius + 1, 2 * radius + 1)));
  }
  return edges;
}

}  // namespace geomr
