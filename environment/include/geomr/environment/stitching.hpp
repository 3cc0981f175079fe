#pragma once
// Stitching camera frames into a cube map (docs/design.md section 9.3; thesis 4.5), CPU reference
// of the GL pass (layered rendering of the far-plane quad into all six faces).
//
// Every frame, the camera image is projected onto its far plane (the plane z = farPlane of the
// camera frame, with the camera pose), and that quad is seen from the probe position: texel
// direction d (world frame) takes the image where the ray probe + s d meets the far plane. The
// texel blends in with alpha A = clamp(min(1 - R, 1) B, 0, 1), R = V.V, V = -1 + 2 uv, uv the
// normalised image coordinate, B the bias (1.4): the image centre replaces what was there, its
// edges fade in; outside the inscribed ellipse nothing is written. Colour and coverage follow
// OpenGL blending C = A c + (1 - A) C, alpha = A + (1 - A) alpha, from black and zero coverage.
// Objects are assumed far away: camera translation only moves the far-plane quad.

#include <array>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/rigid_transform.hpp"
#include "geomr/lighting/cubemap.hpp"

namespace geomr {

struct StitchingOptions {
  int faceSize = 256;       ///< cube face edge, texels
  float bias = 1.4f;        ///< B: larger adds more per frame, smaller gives smoother seams
  double farPlane = 100.0;  ///< metres from the camera along its optical axis
  Eigen::Vector3d probePosition = Eigen::Vector3d::Zero();  ///< world frame, metres
  /// Area-downsample the camera image first when its pixels are finer than the texels (what the
  /// GL version gets from mipmaps); stops aliasing.
  bool prefilterImage = true;
  /// Throws PreconditionError unless faceSize > 0, bias and farPlane are finite and > 0, and
  /// probePosition is finite.
  void validate() const;
};

/// Where one frame lands, shared by the CPU and the GL stitching (coordinates relative to the
/// probe: q = X - probePosition for a world point X, metres).
///
/// The planes come from the frame's view-projection matrix M = P V (Gribb and Hartmann 2001, for
/// the clip volume -w <= x, y, z <= w): left = m4 + m1, right = m4 - m1, top = m4 + m2, bottom =
/// m4 - m2, far = m4 - m3 (m_i the rows of M; P maps the camera frame to clip space with x, y in
/// [-1, 1] across the image's pixel edges and z = w on the plane z = farPlane). The far-plane
/// corners are the intersections of the far plane with two neighbouring side planes.
struct StitchingGeometry {
  Eigen::Matrix4d viewProjection;  ///< M: probe-relative world point (homogeneous) -> clip space
  /// The far plane (n, d), n.q + d = 0, |n| = 1, n pointing back towards the camera (-forward).
  Eigen::Vector4d farPlane;
  /// Far-plane corners at the pixel edges of the image corners, in the order of the normalised
  /// image coordinates uv = (0, 0), (1, 0), (0, 1), (1, 1) (a triangle strip).
  std::array<Eigen::Vector3d, 4> corners;
  Eigen::Matrix3d worldToCamera;  ///< R^T of the pose
  Eigen::Vector3d probeToCamera;  ///< camera centre - probe position
};

/// The geometry of a frame of `intrinsics` and pose `cameraToWorld` for `options` (far plane,
/// probe position). Throws PreconditionError on intrinsics without a positive size, finite focal
/// lengths > 0 and a finite principal point, on a pose with non-finite entries, on invalid
/// `options`, and when the geometry does not fit single precision (the CPU loop and the shaders
/// work in float: a camera some 1e38 m from the probe).
StitchingGeometry stitchingGeometry(const CameraIntrinsics& intrinsics,
                                    const RigidTransform& cameraToWorld,
                                    const StitchingOptions& options);

/// The radiance of stitched maps: premultiplied colour divided by coverage where coverage >
/// minCoverage, 0 elsewhere (CV_32FC3). Shared by the CPU Stitcher and the GL one.
Cubemap stitchedRadiance(const Cubemap& premultiplied, const Cubemap& coverage,
                         float minCoverage = 1e-3f);
/// premultiplied + (1 - coverage) * fill, `fill` of the same face size, CV_32FC3. Throws
/// PreconditionError on mismatched maps.
Cubemap compositeStitched(const Cubemap& premultiplied, const Cubemap& coverage,
                          const Cubemap& fill);

class Stitcher {
 public:
  explicit Stitcher(const StitchingOptions& options = {});

  /// Blends one frame in. `image`: CV_32FC3 linear radiance (srgb8ToRadiance); `intrinsics` of the
  /// image (pinhole; distortion is ignored); `cameraToWorld` its pose. Throws PreconditionError
  /// when the image does not match the intrinsics, or where stitchingGeometry does.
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
