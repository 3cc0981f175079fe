#pragma once
// Environment from a single camera image (docs/design.md section 9.1; Schwandt and Broll, ISMAR
// 2016).
//
// The camera image is the front of a cube map in the *camera frame* (OpenCV axes: +Z forward, +X
// right, +Y down; cube faces as in lighting/cubemap.hpp), its horizontally flipped copy the back.
// Each of the two is split into five regions: the centre rectangle [1 - f, f] x [1 - f, f] (in
// normalised image coordinates) becomes the front (back) face, the four trapezoids between it and
// the image border become the front (back) halves of the four side faces, the image border meeting
// the side faces' middle (90 degrees off axis). Every region reaches its face region by a
// perspective warp (homography), so the cube map is complete: no texel is left without colour.
// The centre fraction follows the thesis, f = 1 - (min(I_h, I_w) - min(O_h, O_w)) / 2 / min(I_h,
// I_w) (I the image, O a face), clamped to [kMinCentreFraction, kMaxCentreFraction]: the formula
// reaches 1 (no side regions) once the face is as large as the image's shorter side (512 px faces
// from 640 x 480 Kinect images give 1.03).
//
// To put the result into the world frame, rotate it with the camera pose
// (rotateCubemap(cube, R^T), R = camera-to-world rotation); EnvironmentEstimator does so.

#include <array>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "geomr/lighting/cubemap.hpp"

namespace geomr {

constexpr double kMinCentreFraction = 0.55;
constexpr double kMaxCentreFraction = 0.85;

struct SingleImageOptions {
  int faceSize = 512;           ///< face edge in texels, even
  double centreFraction = 0.0;  ///< f in (0.5, 1); 0: the thesis formula, clamped (see above)
  /// Throws PreconditionError unless faceSize is even and > 0 and centreFraction is 0 or in (0.5,
  /// 1).
  void validate() const;
  /// The f used for images of `imageSize` pixels.
  double resolveCentreFraction(cv::Size imageSize) const;
};

/// One of the ten regions: the texels `roi` of cube face `face` take the image through the
/// homography `faceToImage` (face texel coordinates with texel centres at integers -> image pixel
/// coordinates, pixel centres at integers, in the unflipped image). `back` regions come from the
/// flipped copy in the single-image method.
struct SingleImageRegion {
  int face = 0;
  cv::Rect roi;
  cv::Matx33d faceToImage;
  bool back = false;
};

/// The ten regions (front, back, eight half side faces) for images of `imageSize`.
std::vector<SingleImageRegion> singleImageRegions(cv::Size imageSize, const SingleImageOptions& o);

/// The single-image method as in the thesis: flip a copy, warp the ten regions with
/// cv::warpPerspective (bilinear, border replicated) every call. `image` is CV_32FC3 linear
/// radiance (srgb8ToRadiance of the camera image) or CV_8UC3; the cube map has its type, in the
/// camera frame.
Cubemap estimateSingleImage(const cv::Mat& image, const SingleImageOptions& options = {});

}  // namespace geomr
