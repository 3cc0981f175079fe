#pragma once
// Stitching camera frames into a cube map (SPEC section 9.3; thesis 4.5), CPU reference of the
// GL pass (layered rendering of the far-plane quad into all six faces).
//
// Every frame, the camera image is projected onto its far plane (the plane z = farPlane of the
// camera frame, with the camera pose), and that quad is seen from the probe position: texel
// direction d (world frame) takes the image where the ray probe + s d meets the far plane. The
// texel blends in with alpha A = clamp(min(1 - R, 1) B, 0, 1), R = V.V, V = -1 + 2 uv, uv the
// normalised image coordinate, B the bias (1.4): the image centre replaces what was there, its
// edges fade in; outside the inscribed ellipse nothing is written. Colour and coverage follow
// OpenGL blending C = A c + (1 - A) C, alpha = A + (1 - A) alpha, from black and zero coverage.
// Objects are assumed far away: camera translation only moves the far-plane quad.

#include <opencv2/core/mat.hpp>

#include "geomr/lighting/cubemap.hpp"
#include "geomr/reconstruction/camera.hpp"
#include "geomr/reconstruction/rigid_transform.hpp"

namespace geomr {

struct StitchingOptions {
  int faceSize = 256;       ///< cube face edge, texels
  float bias = 1.4f;        ///< B: larger adds more per frame, smaller gives smoother seams
  double farPlane = 100.0;  ///< metres from the camera along its optical axis
  cv::Vec3d probePosition{0.0, 0.0, 0.0};  ///< world frame, metres
  /// Area-downsample the camera image first when its pixels are finer than the texels (what the
  /// GL version gets from mipmaps); stops aliasing.
  bool prefilterImage = true;
  /// Throws PreconditionError unless faceSize > 0, bias > 0 and farPlane > 0.
  void validate() const;
};

class Stitcher {
 public:
  explicit Stitcher(const StitchingOptions& options = {});

  /// Blends one frame in. `image`: CV_32FC3 linear radiance (inverseToneMap); `intrinsics` of the
  /// image (pinhole; distortion is ignored); `cameraToWorld` its pose. Throws PreconditionError
  /// when the image does not match the intrinsics.
  void add(const cv::Mat& image, const CameraIntrinsics& intrinsics,
           const RigidTransform& cameraToWorld);
  /// Forgets every frame.
  void reset();

  /// Blended colour per face (CV_32FC3, premultiplied by coverage: black where unseen).
  const Cubemap& premultiplied() const { return mColor; }
  /// Coverage alpha per face (CV_32FC1 in [0, 1]).
  const Cubemap& coverage() const { return mAlpha; }
  /// Colour divided by coverage where coverage > minCoverage, 0 elsewhere (CV_32FC3).
  Cubemap radiance(float minCoverage = 1e-3f) const;
  /// premultiplied() + (1 - coverage) * fill: `fill` (same face size, CV_32FC3, world frame)
  /// completes what the camera has not seen (stitching + LUT).
  Cubemap composite(const Cubemap& fill) const;
  std::size_t frames() const { return mFrames; }
  const StitchingOptions& options() const { return mOptions; }

 private:
  StitchingOptions mOptions;
  Cubemap mColor, mAlpha;
  std::size_t mFrames = 0;
};

}  // namespace geomr
