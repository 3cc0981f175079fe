#include "geomr/environment/stitching.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "bilinear_tap.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

namespace {

constexpr double kPi = 3.14159265358979323846;

/// Bilinear fetch of a CV_32FC3 image at pixel (u, v), border replicated; in bounds for any
/// (u, v), NaN included.
inline cv::Vec3f bilinear(const cv::Mat& img, float u, float v) {
  const BilinearTap t = bilinearTap(u, v, img.cols, img.rows);
  const cv::Vec3f* r0 = img.ptr<cv::Vec3f>(t.y0);
  const cv::Vec3f* r1 = img.ptr<cv::Vec3f>(t.y1);
  return (1 - t.wy) * ((1 - t.wx) * r0[t.x0] + t.wx * r0[t.x1]) +
         t.wy * ((1 - t.wx) * r1[t.x0] + t.wx * r1[t.x1]);
}

/// "(x, y, z)" of a vector, for messages.
std::string describe(const Eigen::Vector3d& p) {
  std::ostringstream s;
  s << '(' << p[0] << ", " << p[1] << ", " << p[2] << ')';
  return s.str();
}

/// True when every entry is finite and stays finite as a float (the CPU loop and the GL shaders
/// work in single precision).
template <typename Derived>
bool finiteAsFloat(const Eigen::MatrixBase<Derived>& m) {
  return (m.array().abs() <= double(std::numeric_limits<float>::max())).all();  // false for NaN
}

}  // namespace

void StitchingOptions::validate() const {
  if (faceSize <= 0 || !(bias > 0.0f) || !(farPlane > 0.0) || !std::isfinite(bias) ||
      !std::isfinite(farPlane)) {
    throw PreconditionError("StitchingOptions: faceSize " + std::to_string(faceSize) + ", bias " +
                            std::to_string(bias) + " and farPlane " + std::to_string(farPlane) +
                            " must all be finite and > 0");
  }
  if (!probePosition.allFinite()) {
    throw PreconditionError("StitchingOptions: probePosition " + describe(probePosition) +
                            " m must be finite");
  }
}

namespace {

/// The point on three planes (n_i . x + d_i = 0): x = -(d1 n2 x n3 + d2 n3 x n1 + d3 n1 x n2) /
/// (n1 . (n2 x n3)).
Eigen::Vector3d intersect(const Eigen::Vector4d& a, const Eigen::Vector4d& b,
                          const Eigen::Vector4d& c) {
  const Eigen::Vector3d na = a.head<3>(), nb = b.head<3>(), nc = c.head<3>();
  const double det = na.dot(nb.cross(nc));
  return -(a[3] * nb.cross(nc) + b[3] * nc.cross(na) + c[3] * na.cross(nb)) / det;
}

}  // namespace

StitchingGeometry stitchingGeometry(const CameraIntrinsics& k, const RigidTransform& pose,
                                    const StitchingOptions& o) {
  if (k.width <= 0 || k.height <= 0 || !(k.fx > 0.0) || !(k.fy > 0.0) || !std::isfinite(k.fx) ||
      !std::isfinite(k.fy) || !std::isfinite(k.cx) || !std::isfinite(k.cy)) {
    throw PreconditionError(
        "stitchingGeometry: intrinsics need a positive size, finite focal lengths > 0 and a "
        "finite principal point");
  }
  if (!pose.rotation().allFinite() || !pose.translation().allFinite()) {
    throw PreconditionError("stitchingGeometry: the camera pose (translation " +
                            describe(pose.translation()) + " m) has non-finite entries");
  }
  o.validate();
  StitchingGeometry g;
  g.worldToCamera = pose.rotation().transpose();
  g.probeToCamera = pose.translation() - o.probePosition;
  // P: camera frame (OpenCV axes) -> clip space; x_ndc = 2 (u + 0.5) / W - 1 for pixel u, the
  // same for y; z_ndc = -1 at `near`, 1 at the far plane.
  const double w = k.width, h = k.height, f = o.farPlane, n = 1e-3 * o.farPlane;
  Eigen::Matrix4d proj;
  proj << 2 * k.fx / w, 0, 2 * (k.cx + 0.5) / w - 1, 0,  //
      0, 2 * k.fy / h, 2 * (k.cy + 0.5) / h - 1, 0,      //
      0, 0, (f + n) / (f - n), -2 * f * n / (f - n),     //
      0, 0, 1, 0;
  // V: probe-relative world -> camera frame, p = R^T (q - probeToCamera).
  Eigen::Matrix4d view = Eigen::Matrix4d::Identity();
  view.topLeftCorner<3, 3>() = g.worldToCamera;
  view.topRightCorner<3, 1>() = -(g.worldToCamera * g.probeToCamera);
  g.viewProjection = proj * view;
  const Eigen::Matrix4d& m = g.viewProjection;
  const Eigen::Vector4d left = (m.row(3) + m.row(0)).transpose();
  const Eigen::Vector4d right = (m.row(3) - m.row(0)).transpose();
  const Eigen::Vector4d top = (m.row(3) + m.row(1)).transpose();
  const Eigen::Vector4d bottom = (m.row(3) - m.row(1)).transpose();
  const Eigen::Vector4d far = (m.row(3) - m.row(2)).transpose();
  g.farPlane = far / far.head<3>().norm();
  g.corners = {intersect(far, left, top), intersect(far, right, top), intersect(far, left, bottom),
               intersect(far, right, bottom)};
  const bool cornersFinite = std::all_of(g.corners.begin(), g.corners.end(),
                                         [](const Eigen::Vector3d& c) { return finiteAsFloat(c); });
  if (!finiteAsFloat(g.viewProjection) || !finiteAsFloat(g.farPlane) || !cornersFinite) {
    throw PreconditionError("stitchingGeometry: camera pose translation " +
                            describe(pose.translation()) + " m, probe at " +
                            describe(o.probePosition) +
                            " m: the far plane overflows single precision (expected |camera - "
                            "probe| well below 3.4e38 m)");
  }
  return g;
}

Stitcher::Stitcher(const StitchingOptions& options) : mOptions(options) {
  mOptions.validate();
  reset();
}

void Stitcher::reset() {
  mColor = Cubemap::create(mOptions.faceSize, CV_32FC3);
  mAlpha = Cubemap::create(mOptions.faceSize, CV_32FC1);
  mFrames = 0;
}

void Stitcher::add(const cv::Mat& input, const CameraIntrinsics& k0, const RigidTransform& pose) {
  requireImage(input, CV_32FC3, cv::Size(k0.width, k0.height), "Stitcher::add", "the image");
  cv::Mat image = input;
  CameraIntrinsics k = k0;
  const int n = mOptions.faceSize;
  if (mOptions.prefilterImage) {
    // Pixels per texel along the optical axis; area-average down to about one (to no fewer than
    // two pixels a side, whatever the focal length).
    const double ratio =
        std::min((kPi / 2.0 / n) * std::min(k.fx, k.fy), std::min(k.width, k.height) / 2.0);
    if (ratio > 1.5) {
      k = k0.scaled(1.0 / ratio);
      cv::resize(image, image, cv::Size(k.width, k.height), 0, 0, cv::INTER_AREA);
    }
  }

  const StitchingGeometry g = stitchingGeometry(k, pose, mOptions);  // checks pose and probe
  const Eigen::Matrix3f rt = g.worldToCamera.cast<float>();
  const Eigen::Vector3f forward = -g.farPlane.head<3>().cast<float>();
  const Eigen::Vector3f probeToCamera = g.probeToCamera.cast<float>();
  const float planeOffset = static_cast<float>(g.farPlane[3]);  // forward . q = planeOffset
  const float fx = static_cast<float>(k.fx), fy = static_cast<float>(k.fy);
  const float cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);
  const float w = static_cast<float>(k.width), h = static_cast<float>(k.height);
  const float bias = mOptions.bias;

  cv::parallel_for_(cv::Range(0, 6 * n), [&](const cv::Range& range) {
    for (int row = range.start; row < range.end; ++row) {
      const int f = row / n, y = row % n;
      cv::Vec3f* color = mColor.faces[f].ptr<cv::Vec3f>(y);
      float* alpha = mAlpha.faces[f].ptr<float>(y);
      for (int x = 0; x < n; ++x) {
        const Eigen::Vector3f d = cubeFaceDirection(f, (x + 0.5f) / n, (y + 0.5f) / n);
        const float denom = forward.dot(d);
        if (denom <= 1e-6f) continue;
        const float s = planeOffset / denom;
        if (s <= 0.0f) continue;
        const Eigen::Vector3f pc = rt * (s * d - probeToCamera);  // far-plane point, camera frame
        const float u = fx * pc[0] / pc[2] + cx, v = fy * pc[1] / pc[2] + cy;
        const float vx = 2.0f * (u + 0.5f) / w - 1.0f, vy = 2.0f * (v + 0.5f) / h - 1.0f;
        const float a = std::clamp(std::min(1.0f - (vx * vx + vy * vy), 1.0f) * bias, 0.0f, 1.0f);
        if (!(a > 0.0f)) continue;  // outside the ellipse, or NaN (pc[2] = 0 in float)
        color[x] = a * bilinear(image, u, v) + (1.0f - a) * color[x];
        alpha[x] = a + (1.0f - a) * alpha[x];
      }
    }
  });
  ++mFrames;
}

Cubemap Stitcher::radiance(float minCoverage) const {
  return stitchedRadiance(mColor, mAlpha, minCoverage);
}

Cubemap Stitcher::composite(const Cubemap& fill) const {
  return compositeStitched(mColor, mAlpha, fill);
}

Cubemap stitchedRadiance(const Cubemap& color, const Cubemap& alpha, float minCoverage) {
  color.validate("stitchedRadiance");
  alpha.validate("stitchedRadiance");
  if (color.type() != CV_32FC3 || alpha.type() != CV_32FC1 || color.size() != alpha.size()) {
    throw PreconditionError("stitchedRadiance: expected CV_32FC3 colour and CV_32FC1 coverage");
  }
  Cubemap out = Cubemap::create(color.size(), CV_32FC3);
  for (int f = 0; f < 6; ++f) {
    out.faces[f].forEach<cv::Vec3f>([&](cv::Vec3f& p, const int* pos) {
      const float a = alpha.faces[f].at<float>(pos[0], pos[1]);
      p = a > minCoverage ? color.faces[f].at<cv::Vec3f>(pos[0], pos[1]) / a : cv::Vec3f(0, 0, 0);
    });
  }
  return out;
}

Cubemap compositeStitched(const Cubemap& color, const Cubemap& alpha, const Cubemap& fill) {
  fill.validate("compositeStitched");
  if (fill.size() != color.size() || fill.type() != CV_32FC3 || alpha.size() != color.size() ||
      alpha.type() != CV_32FC1) {
    throw PreconditionError("compositeStitched: fill must be CV_32FC3 of the stitching face size");
  }
  Cubemap out = Cubemap::create(color.size(), CV_32FC3);
  for (int f = 0; f < 6; ++f) {
    out.faces[f].forEach<cv::Vec3f>([&](cv::Vec3f& p, const int* pos) {
      const float a = alpha.faces[f].at<float>(pos[0], pos[1]);
      p = color.faces[f].at<cv::Vec3f>(pos[0], pos[1]) +
          (1.0f - a) * fill.faces[f].at<cv::Vec3f>(pos[0], pos[1]);
    });
  }
  return out;
}

}  // namespace geomr
