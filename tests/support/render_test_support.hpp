#pragma once
// Helpers of the G-Buffer and lighting tests: one shared headless GL context, synthetic real
// frames with analytic geometry (planes, boxes), ray-sphere intersection.

#include <cmath>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string>

#include <gtest/gtest.h>
#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/gl/gl_context.hpp"

namespace geomr::test {

/// The process-wide GL context (llvmpipe on CPU machines). Created on first use.
inline GlContext& glContext() {
  static std::unique_ptr<GlContext> context = std::make_unique<GlContext>();
  return *context;
}

/// A small pinhole camera: 160 x 120, 60 degrees horizontal field of view by default.
inline CameraIntrinsics smallCamera(int width = 160, int height = 120) {
  const double f = 0.5 * width / std::tan(0.5 * 60.0 * M_PI / 180.0);
  return CameraIntrinsics::fromFocal(width, height, f, f, 0.5 * width - 0.5, 0.5 * height - 0.5);
}

/// Unit direction of the ray through pixel (u, v), camera frame (z = 1 scaled to unit).
inline Eigen::Vector3d pixelRay(const CameraIntrinsics& k, double u, double v) {
  return Eigen::Vector3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0).normalized();
}

/// Smallest t > 0 with |o + t d - c| = r, if any (d unit).
inline std::optional<double> raySphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                       const Eigen::Vector3d& c, double r) {
  const Eigen::Vector3d oc = o - c;
  const double b = oc.dot(d), q = oc.squaredNorm() - r * r, disc = b * b - q;
  if (disc < 0.0) return std::nullopt;
  const double s = std::sqrt(disc);
  if (-b - s > 1e-9) return -b - s;
  if (-b + s > 1e-9) return -b + s;
  return std::nullopt;
}

/// Depth (z, metres) and normals (facing the camera) of the plane {p : n.p = d} for every pixel
/// whose ray meets it in front of the camera; 0 elsewhere.
struct PlaneFrame {
  cv::Mat depth, normals, color;
};
inline PlaneFrame planeFrame(const CameraIntrinsics& k, const Eigen::Vector3d& normal, double d,
                             const cv::Vec3b& color = {128, 128, 128}) {
  PlaneFrame f{cv::Mat::zeros(k.height, k.width, CV_32FC1),
               cv::Mat::zeros(k.height, k.width, CV_32FC3),
               cv::Mat(k.height, k.width, CV_8UC3, cv::Scalar(color[0], color[1], color[2]))};
  Eigen::Vector3d n = normal.normalized();
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d r = pixelRay(k, u, v);
      const double denom = n.dot(r);
      if (std::abs(denom) < 1e-9) continue;
      const double t = d / denom;
      if (t <= 0.0) continue;
      f.depth.at<float>(v, u) = static_cast<float>(t * r.z());
      const Eigen::Vector3d facing = n.dot(r) < 0.0 ? n : Eigen::Vector3d(-n);
      f.normals.at<cv::Vec3f>(v, u) = cv::Vec3f(facing.x(), facing.y(), facing.z());
    }
  }
  return f;
}

/// True when `mask` (CV_8UC1) is within `radius` pixels of a non-zero pixel of `edges`.
inline cv::Mat dilate(const cv::Mat& edges, int radius) {
  cv::Mat out = cv::Mat::zeros(edges.size(), CV_8UC1);
  for (int y = 0; y < edges.rows; ++y)
    for (int x = 0; x < edges.cols; ++x) {
      if (!edges.at<std::uint8_t>(y, x)) continue;
      for (int dy = -radius; dy <= radius; ++dy)
        for (int dx = -radius; dx <= radius; ++dx) {
          const int yy = y + dy, xx = x + dx;
          if (yy >= 0 && xx >= 0 && yy < edges.rows && xx < edges.cols)
            out.at<std::uint8_t>(yy, xx) = 255;
        }
    }
  return out;
}

/// Where a binary mask changes between 4-neighbours.
inline cv::Mat maskEdges(const cv::Mat& mask) {
  cv::Mat e = cv::Mat::zeros(mask.size(), CV_8UC1);
  for (int y = 0; y < mask.rows; ++y)
    for (int x = 0; x < mask.cols; ++x) {
      const bool m = mask.at<std::uint8_t>(y, x) != 0;
      if ((x + 1 < mask.cols && (mask.at<std::uint8_t>(y, x + 1) != 0) != m) ||
          (y + 1 < mask.rows && (mask.at<std::uint8_t>(y + 1, x) != 0) != m)) {
        e.at<std::uint8_t>(y, x) = 255;
        if (x + 1 < mask.cols) e.at<std::uint8_t>(y, x + 1) = 255;
        if (y + 1 < mask.rows) e.at<std::uint8_t>(y + 1, x) = 255;
      }
    }
  return e;
}

}  // namespace geomr::test
