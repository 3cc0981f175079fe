#include "geomr/normals/normal_estimation.hpp"

#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>

#include "geomr/reconstruction/error.hpp"
#include "normal_detail.hpp"

namespace geomr {

namespace detail {

void checkNormalInput(const cv::Mat& depth, const CameraIntrinsics& k, const char* who) {
  const std::string w(who);
  if (depth.empty()) throw PreconditionError(w + ": the depth image is empty");
  if (depth.type() != CV_32FC1) {
    throw PreconditionError(w + ": the depth must be CV_32FC1 (metres), got " +
                            cv::typeToString(depth.type()));
  }
  k.validate(w + " intrinsics");
  if (depth.cols != k.width || depth.rows != k.height) {
    throw PreconditionError(w + ": the depth size " + std::to_string(depth.cols) + " x " +
                            std::to_string(depth.rows) + " differs from the intrinsics' " +
                            std::to_string(k.width) + " x " + std::to_string(k.height));
  }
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
  const int w = depth.cols, h = depth.rows;
  const float* xs = rays.xs.data();
  for (int v = v0; v < v1; ++v) {
    const float* d0 = depth.ptr<float>(v);
    const float* dm = v > 0 ? depth.ptr<float>(v - 1) : nullptr;
    const float* dp = v + 1 < h ? depth.ptr<float>(v + 1) : nullptr;
    const float yc = rays.ys[v];
    const float ym = v > 0 ? rays.ys[v - 1] : 0.0f;
    const float yp = v + 1 < h ? rays.ys[v + 1] : 0.0f;
    cv::Vec3f* out = normals.ptr<cv::Vec3f>(v);
    for (int u = 0; u < w; ++u) {
      const float zc = d0[u];
      out[u] = cv::Vec3f(0.0f, 0.0f, 0.0f);
      if (!validDepth(zc)) continue;
      const float thr = o.jumpBase + o.jumpPerMetre * zc;
      auto linked = [&](float zq) { return validDepth(zq) && std::abs(zq - zc) <= thr; };
      const bool left = u > 0 && linked(d0[u - 1]);
      const bool right = u + 1 < w && linked(d0[u + 1]);
      const bool up = dm != nullptr && linked(dm[u]);
      const bool down = dp != nullptr && linked(dp[u]);
      if (!(left || right) || !(up || down)) continue;
      const float px = xs[u] * zc, py = yc * zc;
      // Horizontal difference a = P(u+1) - P(u-1), one-sided where a side is gated.
      float ax, ay, az;
      {
        const int ua = right ? u + 1 : u, ub = left ? u - 1 : u;
        const float za = d0[ua], zb = d0[ub];
        ax = xs[ua] * za - xs[ub] * zb;
        ay = yc * (za - zb);
        az = za - zb;
      }
      // Vertical difference b = P(v+1) - P(v-1).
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
      Eigen::Matrix3d c;
      c(0, 0) = sxx / n - mx * mx;
      c(0, 1) = c(1, 0) = sxy / n - mx * my;
      c(0, 2) = c(2, 0) = sxz / n - mx * mz;
      c(1, 1) = syy / n - my * my;
      c(1, 2) = c(2, 1) = syz / n - my * mz;
      c(2, 2) = szz / n - mz * mz;
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
      eig.computeDirect(c);
      const Eigen::Vector3d ev = eig.eigenvalues();  // ascending
      // Collinear (or single-point) windows define no plane.
      if (!(ev(1) > 1e-6 * ev(2)) || !(ev(2) > 0.0)) continue;
      const Eigen::Vector3d nrm = eig.eigenvectors().col(0);
      store(out[u], float(nrm.x()), float(nrm.y()), float(nrm.z()), float(pcx), float(pcy), zc);
    }
  }
}

}  // namespace

cv::Mat estimateNormals(const cv::Mat& depth, const CameraIntrinsics& k,
                        const NormalEstimationOptions& options) {
  detail::checkNormalInput(depth, k, "estimateNormals");
  options.validate();
  const Rays rays(k);
  cv::Mat normals(depth.size(), CV_32FC3);
  const bool ls = options.method == NormalMethod::LeastSquares;
  cv::parallel_for_(cv::Range(0, depth.rows), [&](const cv::Range& rows) {
    if (ls) {
      leastSquaresRows(depth, rays, options, normals, rows.start, rows.end);
    } else {
      centralDifferenceRows(depth, rays, options, normals, rows.start, rows.end);
    }
  });
  return normals;
}

}  // namespace geomr
