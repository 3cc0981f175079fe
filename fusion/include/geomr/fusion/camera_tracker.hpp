#pragma once
// Camera tracking on the TSDF, KinectFusion's loop (Newcombe et al., ISMAR 2011), and OpenCV's
// frame-to-frame RGB-D odometries as baselines through the same interface (docs/design.md
// section 5, "Tracking").
//
// Pose convention: every pose here is the *depth camera's* camera-to-world (metres, OpenCV camera
// frame: x right, y down, z forward), which is what the TSDF integrates; the colour camera's pose
// is cameraToWorld * depthToColor^-1 (core/rgbd_frame.hpp). World frame: the first frame's
// cameraToWorld when it has one (so estimated and given trajectories and meshes are directly
// comparable), else the first frame's camera (identity).

#include <array>
#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include <opencv2/core/mat.hpp>

#include "geomr/core/rgbd_frame.hpp"
#include "geomr/core/rigid_transform.hpp"
#include "geomr/fusion/tsdf_volume.hpp"

namespace geomr {

/// How a frame's pose is estimated.
enum class TrackingMethod {
  Geomr,      ///< point-to-plane ICP against the TSDF ray cast at the last good pose
  CvIcp,      ///< cv::rgbd::ICPOdometry, chained frame to frame
  CvRgbd,     ///< cv::rgbd::RgbdOdometry (photometric), chained frame to frame
  CvRgbdIcp,  ///< cv::rgbd::RgbdICPOdometry, chained frame to frame
};

/// "geomr", "cv-icp", "cv-rgbd", "cv-rgbd-icp".
std::string_view trackingMethodName(TrackingMethod method);
/// The inverse of trackingMethodName(); nullopt for any other name.
std::optional<TrackingMethod> parseTrackingMethod(std::string_view name);

/// Depth the tracker aligns (integration always uses the frame's raw depth).
enum class TrackingDepthFilter {
  None,       ///< the raw depth
  Bilateral,  ///< an edge-preserving bilateral filter (KinectFusion's), invalid pixels kept
};

/// Options of a CameraTracker. Lengths in metres, angles in degrees.
struct CameraTrackerOptions {
  TrackingMethod method = TrackingMethod::Geomr;
  TsdfVolumeOptions volume;  ///< of the volume the tracker fuses into

  /// Depth outside [minDepth, maxDepth] is not tracked.
  double minDepth = 0.1;
  double maxDepth = 4.0;
  /// Bilateral by measurement: on 7-Scenes frames 0-49, ATE 0.44 cm with this filter, 0.45 cm
  /// with the raw depth (0.48 and 0.57 cm with a 30 degree normal gate; docs/benchmarks.md).
  TrackingDepthFilter depthFilter = TrackingDepthFilter::Bilateral;
  int bilateralDiameter = 7;          ///< pixels, odd, 3..15
  double bilateralSigmaPixels = 3.0;  ///< spatial sigma, pixels
  double bilateralSigmaDepth = 0.04;  ///< range sigma, metres

  /// Gauss-Newton iterations at pyramid levels 0 (full resolution), 1 (half) and 2 (quarter),
  /// run coarse to fine; each 0..50, level 0 at least 1 (it measures the inliers). KinectFusion
  /// runs 10, 5, 4; on 7-Scenes frames 0-49 (docs/benchmarks.md) 2 at full resolution give the
  /// ATE of 4 (0.418 cm), after the coarse levels have converged.
  std::array<int, 3> iterations = {2, 5, 4};
  /// The model view (the ray cast) is cast at the coarsest of full, half and quarter resolution
  /// that is at least this many pixels wide (>= 1; the camera's width or more: full resolution).
  /// The finer frame levels associate projectively with it (the plane of the nearest model
  /// pixel), the levels at or below its resolution use it directly (Geomr). 160 by measurement:
  /// on 7-Scenes frames 0-49 (640 x 480) ATE 0.418 cm at 160 x 120, 0.42 cm at 320 x 240, 0.44 cm
  /// at 640 x 480 (a 160 x 120 view at 1.5 m samples the 1 cm voxel surface about once per voxel),
  /// for a sixteenth of the rays; exact synthetic depth at finer voxels needs more (the tests).
  int modelWidth = 160;
  /// Correspondence gates of the projective data association (Geomr): point distance and the
  /// angle between the frame's and the model's normals.
  double maxPointDistance = 0.05;
  double maxNormalAngleDeg = 45.0;
  /// Huber threshold of the point-to-plane residual (Geomr): weight 1 below, delta / |r| above.
  double huberDelta = 0.005;
  /// Weight each residual by the inverse variance of the depth noise at its depth (Kinect's
  /// axial model, Nguyen et al. 2012: 1.2 mm + 1.9 mm (z - 0.4)^2), the Huber threshold above
  /// then applying at 1 m (Geomr).
  bool noiseWeighting = true;

  /// Tracking health: a frame is lost (not integrated, pose kept at the last good one) when
  /// fewer than minInlierFraction of its valid tracking pixels are inliers at full resolution
  /// (Geomr), when the RMS point-to-plane residual of the inliers exceeds maxResidualRms
  /// (Geomr), when the odometry fails (cv methods), or when the pose moved more than
  /// maxTranslationJump / maxRotationJumpDeg from the last good pose.
  double minInlierFraction = 0.3;
  double maxResidualRms = 0.015;
  double maxTranslationJump = 0.15;
  double maxRotationJumpDeg = 15.0;

  /// Throws PreconditionError naming the option unless every value is finite and in range
  /// (volume.validate() included): 0 <= minDepth < maxDepth, the filter values above, modelWidth,
  /// gates and thresholds > 0, maxNormalAngleDeg in (0, 90], minInlierFraction in [0, 1].
  void validate() const;
};

/// What CameraTracker::track() did with one frame.
struct TrackingResult {
  std::size_t frame = 0;  ///< RgbdFrame::index
  /// The depth camera's camera-to-world: the tracked pose, or the last good pose when lost
  /// (the initial pose while no frame has been integrated). Always finite and rigid.
  RigidTransform cameraToWorld;
  bool lost = false;
  std::string lostReason;  ///< one line, empty unless lost
  bool integrated = false;
  std::size_t validPixels = 0;  ///< tracking depth pixels in [minDepth, maxDepth], full resolution
  std::size_t inliers = 0;      ///< correspondences at full resolution, last iteration (Geomr)
  double residualRms = 0.0;     ///< RMS point-to-plane residual of the inliers, metres (Geomr)
  int iterations = 0;           ///< Gauss-Newton iterations, all levels (Geomr)
  double trackMs = 0.0;         ///< filtering, pyramids and alignment
  double integrateMs = 0.0;     ///< TsdfVolume::integrate
  double rayCastMs = 0.0;       ///< the model view (Geomr; 0 when the model had not changed)
};

/// Tracks a depth stream and fuses it into a TSDF volume the tracker owns.
///
/// The first frame is placed at its cameraToWorld (identity when it has none) and integrated.
/// Each later frame is aligned, and integrated at the aligned pose unless it is lost:
///  - Geomr: the model view (depth and normals of TsdfVolume::rayCast) at the last good pose is
///    the reference; the frame's vertices and normals (from the filtered depth) on a 3-level
///    pyramid are aligned to it coarse to fine by point-to-plane Gauss-Newton on SE(3) with Huber
///    weights and projective data association (the 6 x 6 normal equations solved by LDLT).
///  - cv methods: the OpenCV odometry between the frame and the last good frame, chained.
/// A lost frame changes nothing: the next frame is aligned from the last good pose against the
/// same reference. When the camera does not come back near that pose, every later frame stays
/// lost (there is no relocalisation). Later frames' cameraToWorld are ignored.
class CameraTracker {
 public:
  /// Throws PreconditionError when `options` are invalid.
  explicit CameraTracker(const CameraTrackerOptions& options = {});
  ~CameraTracker();
  CameraTracker(CameraTracker&&) noexcept;
  CameraTracker& operator=(CameraTracker&&) noexcept;
  CameraTracker(const CameraTracker&) = delete;
  CameraTracker& operator=(const CameraTracker&) = delete;

  const CameraTrackerOptions& options() const;

  /// Tracks and integrates `frame` (its depth in the depth camera's grid; its colour is fused
  /// when it is registered to the depth). Throws FrameError naming the frame when it has no
  /// depth, a depth camera with lens distortion, a depth size other than the first frame's, or
  /// (CvRgbd, CvRgbdIcp) no colour registered to the depth. Frames without usable depth, and
  /// every failure of the alignment, are lost frames, never exceptions.
  TrackingResult track(const RgbdFrame& frame);

  /// The fused volume (extract its mesh, ray cast it).
  TsdfVolume& volume();
  const TsdfVolume& volume() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> mImpl;
};

}  // namespace geomr
