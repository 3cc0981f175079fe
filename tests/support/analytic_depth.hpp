#pragma once
// Exact depth images of analytic scenes for the fusion tests: a scene is the ray parameter of
// its first hit, rendered by a pinhole camera at a pose.

#include <cmath>
#include <functional>
#include <optional>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/rigid_transform.hpp"

namespace geomr::test {

/// Ray parameter of the first hit of origin + t * dir (t > 0, dir not necessarily unit), or
/// nullopt.
using RayHit = std::function<std::optional<double>(const Eigen::Vector3d&, const Eigen::Vector3d&)>;

/// Camera-to-world pose of a camera at `eye` looking at `target` (OpenCV frame: y down).
inline RigidTransform lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                             Eigen::Vector3d down = Eigen::Vector3d(0, 1, 0)) {
  const Eigen::Vector3d z = (target - eye).normalized();
  if (std::abs(z.dot(down)) > 0.99) down = Eigen::Vector3d(0, 0, 1);
  const Eigen::Vector3d x = down.cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r << x, y, z;
  return RigidTransform(r, eye);
}

/// The sphere of centre `c` and radius `r`, seen from outside.
inline RayHit sphereHit(const Eigen::Vector3d& c, double r) {
  return [c, r](const Eigen::Vector3d& o, const Eigen::Vector3d& d) -> std::optional<double> {
    const Eigen::Vector3d oc = o - c;
    const double a = d.squaredNorm(), b = oc.dot(d), cc = oc.squaredNorm() - r * r;
    const double disc = b * b - a * cc;
    if (disc < 0) return std::nullopt;
    const double t = (-b - std::sqrt(disc)) / a;
    return t > 0 ? std::optional<double>(t) : std::nullopt;
  };
}

/// The plane n . x = offset, only hit from the side n points to.
inline RayHit planeHit(const Eigen::Vector3d& n, double offset) {
  return [n, offset](const Eigen::Vector3d& o, const Eigen::Vector3d& d) -> std::optional<double> {
    const double denom = n.dot(d);
    if (denom >= 0) return std::nullopt;
    const double t = (offset - n.dot(o)) / denom;
    return t > 0 ? std::optional<double>(t) : std::nullopt;
  };
}

/// Exact depth (CV_32FC1, metres along the optical axis, 0 = no hit) of `scene` seen by the
/// camera `k` at `pose` (camera-to-world).
inline cv::Mat renderDepth(const RayHit& scene, const CameraIntrinsics& k,
                           const RigidTransform& pose) {
  cv::Mat depth(k.height, k.width, CV_32FC1, cv::Scalar(0));
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d rayCam((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);  // z = 1
      const auto t = scene(pose.translation(), pose.rotation() * rayCam);
      if (t) depth.at<float>(v, u) = static_cast<float>(*t);  // t is z since rayCam.z = 1
    }
  }
  return depth;
}

}  // namespace geomr::test
