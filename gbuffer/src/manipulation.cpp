// Heightfields on real planes replace depth and normals in their footprint (docs/design.md section
// 6).

#include "geomr/gbuffer/manipulation.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

namespace {
constexpr float kPi = 3.14159265358979f;

/// Orthonormal in-plane basis (u, w) of the plane with normal `up`.
void planeBasis(const Eigen::Vector3f& up, Eigen::Vector3f& u, Eigen::Vector3f& w) {
  const Eigen::Vector3f a =
      std::abs(up.x()) < 0.9f ? Eigen::Vector3f::UnitX() : Eigen::Vector3f::UnitZ();
  u = up.cross(a).normalized();
  w = up.cross(u);
}
}  // namespace

float Heightfield::heightAt(float rho, float angle) const {
  if (!(rho < radius)) return 0.0f;
  const float cap = 0.5f * height * (1.0f + std::cos(kPi * rho / radius));
  switch (shape) {
    case HeightfieldShape::Bump:
      return cap;
    case HeightfieldShape::Dent:
      return -cap;
    case HeightfieldShape::Rock: {
      // Lumps that vanish at the centre and the rim, so the surface stays C1 there.
      const float s = std::sin(kPi * rho / radius);
      return cap * (1.0f + 0.35f * s * std::sin(3.0f * angle + 0.7f) +
                    0.2f * s * std::sin(5.0f * angle + 2.1f));
    }
  }
  return cap;
}

Eigen::Vector3f Heightfield::normalAt(const Eigen::Vector3f& d) const {
  Eigen::Vector3f u, w;
  planeBasis(up, u, w);
  const float x = d.dot(u), y = d.dot(w);
  auto h = [&](float px, float py) {
    return heightAt(std::sqrt(px * px + py * py), std::atan2(py, px));
  };
  const float e = 1e-4f * radius;
  const float gx = (h(x + e, y) - h(x - e, y)) / (2.0f * e);
  const float gy = (h(x, y + e) - h(x, y - e)) / (2.0f * e);
  return (up - gx * u - gy * w).normalized();
}

int applyHeightfield(const Heightfield& field, const CameraIntrinsics& k, cv::Mat& depth,
                     cv::Mat& normals, cv::Mat* mask, float occluderMargin) {
  const cv::Size size(k.width, k.height);
  requireImage(depth, CV_32FC1, size, "applyHeightfield", "depth");
  requireImage(normals, CV_32FC3, size, "applyHeightfield", "normals");
  if (!(field.radius > 0.0f) || !std::isfinite(field.height) || !field.centre.allFinite() ||
      std::abs(field.up.norm() - 1.0f) > 1e-3f) {
    throw PreconditionError("applyHeightfield: radius > 0, finite height and a unit normal");
  }
  if (mask) *mask = cv::Mat::zeros(depth.size(), CV_8UC1);
  Eigen::Vector3f u, w;
  planeBasis(field.up, u, w);
  const float maxH = std::abs(field.height) * 1.6f + 1e-4f;  // Rock lumps reach 1.55 H
  const float cUp = field.centre.dot(field.up);
  // Only pixels inside the image of the footprint cylinder (rim at heights -maxH..maxH) can hit.
  int u0 = depth.cols, u1 = -1, v0 = depth.rows, v1 = -1;
  for (int i = 0; i < 64; ++i) {
    const float a = 2.0f * kPi * i / 64;
    for (float h : {-maxH, maxH}) {
      const Eigen::Vector3f p =
          field.centre + field.radius * (std::cos(a) * u + std::sin(a) * w) + h * field.up;
      if (!(p.z() > 1e-3f)) {  // the footprint reaches behind the camera: scan everything
        u0 = 0, v0 = 0, u1 = depth.cols - 1, v1 = depth.rows - 1;
        continue;
      }
      const float px = static_cast<float>(k.fx * p.x() / p.z() + k.cx);
      const float py = static_cast<float>(k.fy * p.y() / p.z() + k.cy);
      u0 = std::min(u0, static_cast<int>(std::floor(px)) - 1);
      u1 = std::max(u1, static_cast<int>(std::ceil(px)) + 1);
      v0 = std::min(v0, static_cast<int>(std::floor(py)) - 1);
      v1 = std::max(v1, static_cast<int>(std::ceil(py)) + 1);
    }
  }
  u0 = std::max(u0, 0), v0 = std::max(v0, 0);
  u1 = std::min(u1, depth.cols - 1), v1 = std::min(v1, depth.rows - 1);
  int replaced = 0;
  for (int v = v0; v <= v1; ++v) {
    for (int x = u0; x <= u1; ++x) {
      const Eigen::Vector3f r(static_cast<float>((x - k.cx) / k.fx),
                              static_cast<float>((v - k.cy) / k.fy), 1.0f);
      const float a = r.dot(field.up);
      if (!(a < -1e-6f)) continue;  // the ray does not descend onto the plane's front side
      // Height of the ray point above the plane: s(t) = t a - c.up, decreasing in t.
      // s(t) = +maxH at t1 and -maxH at t0 (a < 0, so t1 < t0): the surface lies in between.
      const float t0 = (cUp - maxH) / a;
      const float t1 = (cUp + maxH) / a;
      const float tNear = std::max(1e-3f, std::min(t0, t1)), tFar = std::max(t0, t1);
      if (tFar <= tNear) continue;
      auto g = [&](float t, Eigen::Vector3f& d) {
        const Eigen::Vector3f p = t * r - field.centre;
        const float s = p.dot(field.up);
        d = p - s * field.up;
        return s - field.heightAt(d.norm(), std::atan2(d.dot(w), d.dot(u)));
      };
      // March to the first crossing (the visible surface), then bisect.
      constexpr int kSteps = 48;
      Eigen::Vector3f d;
      float prevT = tNear, prevG = g(tNear, d);
      float hitT = -1.0f;
      for (int i = 1; i <= kSteps && hitT < 0.0f; ++i) {
        const float t = tNear + (tFar - tNear) * i / kSteps;
        const float gt = g(t, d);
        if (prevG > 0.0f && gt <= 0.0f) {
          float lo = prevT, hi = t;
          for (int b = 0; b < 40; ++b) {
            const float mid = 0.5f * (lo + hi);
            (g(mid, d) > 0.0f ? lo : hi) = mid;
          }
          hitT = 0.5f * (lo + hi);
        }
        prevT = t;
        prevG = gt;
      }
      if (hitT < 0.0f) continue;
      g(hitT, d);
      if (!(d.norm() < field.radius)) continue;  // the plane itself: unchanged
      const float z = hitT;                      // r.z = 1
      float& real = depth.at<float>(v, x);
      if (real > 0.0f && real < z - occluderMargin) continue;  // real geometry in front
      if (real > 0.0f) {
        // Only the plane carries the heightfield: where the real surface lies well behind the
        // plane (past a table's edge), the pixel keeps its depth.
        const Eigen::Vector3f pr = r * real - field.centre;
        if (pr.dot(field.up) < -(occluderMargin + std::abs(field.height))) continue;
      }
      real = z;
      const Eigen::Vector3f n = field.normalAt(d);
      normals.at<cv::Vec3f>(v, x) = cv::Vec3f(n.x(), n.y(), n.z());
      if (mask) mask->at<std::uint8_t>(v, x) = 255;
      ++replaced;
    }
  }
  return replaced;
}

}  // namespace geomr
