#pragma once

#include <array>
#include <string>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

namespace geomr {

/// Pinhole camera with optional Brown-Conrady lens distortion.
///
/// Frame: OpenCV camera frame (x right, y down, z forward), metres. Pixel (u, v) has its centre at
/// integer coordinates, so the principal point of a 640 x 480 camera is about (319.5, 239.5).
/// Distortion coefficients follow OpenCV's order (k1, k2, p1, p2, k3) and map undistorted
/// normalised coordinates to distorted ones, as cv::projectPoints does.
struct CameraIntrinsics {
  int width = 0;                       ///< image width in pixels
  int height = 0;                      ///< image height in pixels
  double fx = 0.0, fy = 0.0;           ///< focal lengths in pixels
  double cx = 0.0, cy = 0.0;           ///< principal point in pixels
  std::array<double, 5> distortion{};  ///< k1, k2, p1, p2, k3 (all zero: no distortion)

  static CameraIntrinsics fromFocal(int width, int height, double fx, double fy, double cx,
                                    double cy);
  /// Intrinsics of a camera with the given horizontal field of view (radians), square pixels and
  /// the principal point at the image centre, as OpenNI2 reports sensors without calibration.
  static CameraIntrinsics fromHorizontalFov(int width, int height, double hfovRadians);

  bool hasDistortion() const;

  /// Throws InputError naming `what` unless the size is in [1, 16384] pixels, fx and fy are in
  /// [0.1, 1e6] pixels, |cx| and |cy| are at most 1e5 pixels and the distortion is finite: the
  /// ranges in which pixel and ray arithmetic stays finite in single precision.
  void validate(const std::string& what) const;

  /// Projects a point in the camera frame (z > 0) to pixel coordinates, applying distortion.
  Eigen::Vector2d project(const Eigen::Vector3d& pointCamera) const;
  /// Back-projects pixel (u, v) with depth z (metres along the optical axis) to the camera frame.
  /// Inverts the distortion iteratively when present.
  Eigen::Vector3d backproject(double u, double v, double z) const;

  /// The 3 x 3 matrix K.
  cv::Matx33d matrix() const;
  /// The intrinsics of the image region `roi` (pixels) of this camera.
  CameraIntrinsics cropped(const cv::Rect& roi) const;
  /// The intrinsics after resizing the image by `scale` (pixel centres kept consistent).
  CameraIntrinsics scaled(double scale) const;
};

bool operator==(const CameraIntrinsics& a, const CameraIntrinsics& b);

/// Applies Brown-Conrady distortion (k1, k2, p1, p2, k3; OpenCV's model) to normalised image
/// coordinates (x, y) = (X / Z, Y / Z) in place. Inline: it runs per pixel in mapping loops.
inline void distortNormalised(const std::array<double, 5>& d, double& x, double& y) {
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]));
  const double xd = x * radial + 2.0 * d[2] * x * y + d[3] * (r2 + 2.0 * x * x);
  const double yd = y * radial + d[2] * (r2 + 2.0 * y * y) + 2.0 * d[3] * x * y;
  x = xd;
  y = yd;
}

}  // namespace geomr
