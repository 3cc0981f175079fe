#include "geomr/normals/normal_estimation.hpp"

#include <cmath>
#include <string>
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
inline void store(cv::Vec3f& out, float nx, float ny, float nz, float px, float py, float pz) {
  const float len2 = nx * nx + ny * ny + nz * nz;
  if (!(len2 > 0.0f) || !std::isfinite(len2)) {
    out = cv::Vec3f(0.0f, 0.0f, 0.0f);
    return;
  }
  float s = 1.0f / std::sqrt(len2);
  if (nx * px + ny * py + nz * pz > 0.0f) s = -s;
  out = cv::Vec3f(nx * s, ny * s, nz * s);
}

void centralDifferenceRows(const cv::Mat& depth, const Rays& rays, const NormalEstimationOptions& o,
                           cv::Mat& normals, int v0, int v1) {
  const int w = depth.cols, h = depth.rows, r = o.radius;
  const float* xs = rays.xs.data();
  for (int v = v0; v < v1; ++v) {
    const float* d0 = depth.ptr<float>(v);
    const float* dm = v - r >= 0 ? depth.ptr<float>(v - r) : nullptr;
    const float* dp = v + r < h ? depth.ptr<float>(v + r) : nullptr;
    const float yc = rays.ys[v];
    const float ym = v - r >= 0 ? rays.ys[v - r] : 0.0f;
    const float yp = v + r < h ? rays.ys[v + r] : 0.0f;
    cv::Vec3f* out = normals.ptr<cv::Vec3f>(v);
    for (int u = 0; u < w; ++u) {
      const float zc = d0[u];
      out[u] = cv::Vec3f(0.0f, 0.0f, 0.0f);
      if (!validDepth(zc)) continue;
      // The jump threshold is per pixel of distance: neighbours r pixels away may differ r times.
      const float thr = (o.jumpBase + o.jumpPerMetre * zc) * static_cast<float>(r);
      auto linked = [&](float zq) { return validDepth(zq) && std::abs(zq - zc) <= thr; };
      const bool left = u - r >= 0 && linked(d0[u - r]);
      const bool right = u + r < w && linked(d0[u + r]);
      const bool up = dm != nullptr && linked(dm[u]);
      const bool down = dp != nullptr && linked(dp[u]);
      if (!(left || right) || !(up || down)) continue;
      const float px = xs[u] * zc, py = yc * zc;
      // Horizontal difference a = P(u+r) - P(u-r), one-sided where a side is gated.
      float ax, ay, az;
      {
        const int ua = right ? u + r : u, ub = left ? u - r : u;
        const float za = d0[ua], zb = d0[ub];
        ax = xs[ua] * za - xs[ub] * zb;
        ay = yc * (za - zb);
        az = za - zb;
      }
      // Vertical difference b = P(v+r) - P(v-r).
      float bx, by, bz;
      {
        const float za = down ? dp[u] : zc, zb = up ? dm[u] : zc;
        const float ya = down ? yp : yc, yb = up ? ym : yc;
        bx = xs[u] * (za - zb);
        by = ya * za - yb * zb;
        bz = za - zb;
      }
      // n = b x a points towards the camera for a surface seen from it (u right, v down).
      store(out[u], by * az - bz * ay, bz * ax - bx * az, bx * ay - by * ax, px, py, zc);
    }
  }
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
      store(out[u], float(nrm[0]), float(nrm[1]), float(nrm[2]), float(pcx), float(pcy), zc);
    }
  }
}

/// Central differences of box-averaged points: `points` holds per pixel the mean of the valid
/// back-projected points of its (2 s + 1)^2 window (or its own point near depth edges, where the
/// window mean departs from the centre by more than the jump threshold), z = 0 where invalid.
void smoothedDifferenceRows(const cv::Mat& points, const NormalEstimationOptions& o,
                            cv::Mat& normals, int v0, int v1) {
  const int w = points.cols, h = points.rows, r = o.radius;
  const float scale = static_cast<float>(r);
  for (int v = v0; v < v1; ++v) {
    const cv::Vec3f* p0 = points.ptr<cv::Vec3f>(v);
    const cv::Vec3f* pm = v - r >= 0 ? points.ptr<cv::Vec3f>(v - r) : nullptr;
    const cv::Vec3f* pp = v + r < h ? points.ptr<cv::Vec3f>(v + r) : nullptr;
    cv::Vec3f* out = normals.ptr<cv::Vec3f>(v);
    for (int u = 0; u < w; ++u) {
      out[u] = cv::Vec3f(0.0f, 0.0f, 0.0f);
      const cv::Vec3f& c = p0[u];
      if (!(c[2] > 0.0f)) continue;
      const float thr = (o.jumpBase + o.jumpPerMetre * c[2]) * scale;
      auto linked = [&](const cv::Vec3f& q) { return q[2] > 0.0f && std::abs(q[2] - c[2]) <= thr; };
      const bool left = u - r >= 0 && linked(p0[u - r]);
      const bool right = u + r < w && linked(p0[u + r]);
      const bool up = pm != nullptr && linked(pm[u]);
      const bool down = pp != nullptr && linked(pp[u]);
      if (!(left || right) || !(up || down)) continue;
      const cv::Vec3f a = (right ? p0[u + r] : c) - (left ? p0[u - r] : c);
      const cv::Vec3f b = (down ? pp[u] : c) - (up ? pm[u] : c);
      store(out[u], b[1] * a[2] - b[2] * a[1], b[2] * a[0] - b[0] * a[2], b[0] * a[1] - b[1] * a[0],
            c[0], c[1], c[2]);
    }
  }
}

/// The smoothed point image of smoothedDifferenceRows().
cv::Mat smoothedPoints(const cv::Mat& depth, const Rays& rays, const NormalEstimationOptions& o) {
  cv::Mat points(depth.size(), CV_32FC4);
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    cv::Vec4f* p = points.ptr<cv::Vec4f>(v);
    for (int u = 0; u < depth.cols; ++u) {
      const float z = d[u];
      p[u] = validDepth(z) ? cv::Vec4f(rays.xs[u] * z, rays.ys[v] * z, z, 1.0f)
                           : cv::Vec4f(0.0f, 0.0f, 0.0f, 0.0f);
    }
  }
  cv::Mat sums;
  const int size = 2 * o.smoothing + 1;
  cv::boxFilter(points, sums, CV_32F, cv::Size(size, size), cv::Point(-1, -1), false,
                cv::BORDER_CONSTANT);
  cv::Mat out(depth.size(), CV_32FC3);
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    const cv::Vec4f* p = points.ptr<cv::Vec4f>(v);
    const cv::Vec4f* s = sums.ptr<cv::Vec4f>(v);
    cv::Vec3f* q = out.ptr<cv::Vec3f>(v);
    for (int u = 0; u < depth.cols; ++u) {
      const float z = d[u];
      if (!validDepth(z)) {
        q[u] = cv::Vec3f(0.0f, 0.0f, 0.0f);
        continue;
      }
      const float inv = 1.0f / s[u][3];
      const float meanZ = s[u][2] * inv;
      q[u] = std::abs(meanZ - z) <= o.jumpBase + o.jumpPerMetre * z
                 ? cv::Vec3f(s[u][0] * inv, s[u][1] * inv, meanZ)
                 : cv::Vec3f(p[u][0], p[u][1], p[u][2]);
    }
  }
  return out;
}

}  // namespace

cv::Mat estimateNormals(const cv::Mat& depth, const CameraIntrinsics& k,
                        const NormalEstimationOptions& options) {
  detail::checkNormalInput(depth, k, "estimateNormals");
  options.validate();
  const Rays rays(k);
  cv::Mat normals(depth.size(), CV_32FC3);
  const bool ls = options.method == NormalMethod::LeastSquares;
  const cv::Mat points =
      !ls && options.smoothing > 0 ? smoothedPoints(depth, rays, options) : cv::Mat();
  cv::parallel_for_(cv::Range(0, depth.rows), [&](const cv::Range& rows) {
    if (ls) {
      leastSquaresRows(depth, rays, options, normals, rows.start, rows.end);
    } else if (!points.empty()) {
      smoothedDifferenceRows(points, options, normals, rows.start, rows.end);
    } else {
      centralDifferenceRows(depth, rays, options, normals, rows.start, rows.end);
    }
  });
  return normals;
}

cv::Mat depthEdgeMask(const cv::Mat& depth, const NormalEstimationOptions& options, int radius) {
  requireImage(depth, CV_32FC1, "depthEdgeMask", "the depth (metres)");
  options.validate();
  if (radius < 0) throw PreconditionError("depthEdgeMask: radius must be >= 0");
  cv::Mat edges(depth.size(), CV_8UC1, cv::Scalar(0));
  const auto jump = [&](float a, float b) {
    const bool va = validDepth(a), vb = validDepth(b);
    if (va != vb) return true;
    return va && std::abs(a - b) > options.jumpBase + options.jumpPerMetre * std::min(a, b);
  };
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    const float* next = v + 1 < depth.rows ? depth.ptr<float>(v + 1) : nullptr;
    std::uint8_t* e = edges.ptr<std::uint8_t>(v);
    std::uint8_t* en = next ? edges.ptr<std::uint8_t>(v + 1) : nullptr;
    for (int u = 0; u < depth.cols; ++u) {
      if (u + 1 < depth.cols && jump(d[u], d[u + 1])) e[u] = e[u + 1] = 255;
      if (next && jump(d[u], next[u])) e[u] = en[u] = 255;
    }
  }
  if (radius > 0) {
    cv::dilate(edges, edges,
               cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * radius + 1, 2 * radius + 1)));
  }
  return edges;
}

}  // namespace geomr
