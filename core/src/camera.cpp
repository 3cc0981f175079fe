#include "geomr/core/camera.hpp"

#include <cmath>
#include <sstream>

#include "geomr/core/error.hpp"

namespace geomr {

CameraIntrinsics CameraIntrinsics::fromFocal(int width, int height, double fx, double fy, double cx,
                                             double cy) {
  CameraIntrinsics k;
  k.width = width;
  k.height = height;
  k.fx = fx;
  k.fy = fy;
  k.cx = cx;
  k.cy = cy;
  return k;
}

CameraIntrinsics CameraIntrinsics::fromHorizontalFov(int width, int height, double hfovRadians) {
  const double f = 0.5 * width / std::tan(0.5 * hfovRadians);
  return fromFocal(width, height, f, f, 0.5 * width - 0.5, 0.5 * height - 0.5);
}

bool CameraIntrinsics::hasDistortion() const {
  for (double d : distortion) {
    if (d != 0.0) return true;
  }
  return false;
}

namespace {

// Ranges of validate(). They keep the pixel and ray arithmetic finite and meaningful in float
// (ray tables, TSDF projection, G-Buffer matrices): with them |(u - cx) / fx| stays below about
// 1.2e6 for every pixel, and fx * x + cx is a few pixels of float rounding at worst.
constexpr int kMaxImageSize = 16384;  ///< pixels per side (the usual GL texture limit)
/// Focal lengths, pixels: 0.1 px is a field of view of 2 atan(w / 0.2) (over 177 degrees even
/// 8 px wide, as `env-eval --fov 170 --width 8` asks); 1e6 px is under 1 degree over 16384 px.
constexpr double kMinFocal = 0.1, kMaxFocal = 1e6;
/// Principal point, pixels from the image origin: cropped cameras put it outside the image, but
/// never farther than a few image sizes.
constexpr double kMaxPrincipalPoint = 1e5;

}  // namespace

void CameraIntrinsics::validate(const std::string& what) const {
  std::ostringstream why;
  if (width <= 0 || height <= 0) {
    why << "image size " << width << " x " << height << " (expected positive)";
  } else if (width > kMaxImageSize || height > kMaxImageSize) {
    why << "image size " << width << " x " << height << " (expected at most " << kMaxImageSize
        << " pixels per side)";
  } else if (!std::isfinite(fx) || !std::isfinite(fy) || fx <= 0.0 || fy <= 0.0) {
    why << "focal length fx = " << fx << ", fy = " << fy << " (expected finite and > 0)";
  } else if (fx < kMinFocal || fy < kMinFocal || fx > kMaxFocal || fy > kMaxFocal) {
    why << "focal length fx = " << fx << ", fy = " << fy << " (expected " << kMinFocal << " to "
        << kMaxFocal << " pixels)";
  } else if (!std::isfinite(cx) || !std::isfinite(cy)) {
    why << "principal point cx = " << cx << ", cy = " << cy << " (expected finite)";
  } else if (std::abs(cx) > kMaxPrincipalPoint || std::abs(cy) > kMaxPrincipalPoint) {
    why << "principal point cx = " << cx << ", cy = " << cy
        << " (expected |cx|, |cy| <= " << kMaxPrincipalPoint << " pixels)";
  } else {
    for (double d : distortion) {
      if (!std::isfinite(d)) why << "distortion coefficient " << d << " (expected finite)";
    }
  }
  if (!why.str().empty()) throw InputError(what + ": invalid intrinsics: " + why.str());
}

Eigen::Vector2d CameraIntrinsics::project(const Eigen::Vector3d& p) const {
  double x = p.x() / p.z();
  double y = p.y() / p.z();
  if (hasDistortion()) distortNormalised(distortion, x, y);
  return {fx * x + cx, fy * y + cy};
}

Eigen::Vector3d CameraIntrinsics::backproject(double u, double v, double z) const {
  const double xd = (u - cx) / fx;
  const double yd = (v - cy) / fy;
  double x = xd, y = yd;
  if (hasDistortion()) {
    // Fixed-point inversion as in cv::undistortPoints (converges for moderate distortion).
    const auto [k1, k2, p1, p2, k3] = distortion;
    for (int it = 0; it < 20; ++it) {
      const double r2 = x * x + y * y;
      const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
      const double dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
      const double dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
      x = (xd - dx) / radial;
      y = (yd - dy) / radial;
    }
  }
  return {x * z, y * z, z};
}

cv::Matx33d CameraIntrinsics::matrix() const { return {fx, 0, cx, 0, fy, cy, 0, 0, 1}; }

CameraIntrinsics CameraIntrinsics::cropped(const cv::Rect& roi) const {
  if (roi.x < 0 || roi.y < 0 || roi.width <= 0 || roi.height <= 0 || roi.x + roi.width > width ||
      roi.y + roi.height > height) {
    throw PreconditionError("crop rectangle outside the image");
  }
  CameraIntrinsics k = *this;
  k.width = roi.width;
  k.height = roi.height;
  k.cx -= roi.x;
  k.cy -= roi.y;
  return k;
}

CameraIntrinsics CameraIntrinsics::scaled(double s) const {
  if (!(s > 0.0)) throw PreconditionError("scale must be positive");
  CameraIntrinsics k = *this;
  k.width = static_cast<int>(std::lround(width * s));
  k.height = static_cast<int>(std::lround(height * s));
  k.fx *= s;
  k.fy *= s;
  // Pixel centres at integers: u' + 0.5 = s (u + 0.5).
  k.cx = (cx + 0.5) * s - 0.5;
  k.cy = (cy + 0.5) * s - 0.5;
  return k;
}

bool operator==(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy &&
         a.cx == b.cx && a.cy == b.cy && a.distortion == b.distortion;
}

}  // namespace geomr
