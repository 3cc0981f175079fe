#pragma once

#include <optional>

#include <opencv2/core/mat.hpp>

#include "geomr/conditioning/depth_mapping.hpp"
#include "geomr/conditioning/edge_refinement.hpp"
#include "geomr/conditioning/guided_filter.hpp"
#include "geomr/conditioning/hole_filling.hpp"
#include "geomr/core/camera.hpp"
#include "geomr/core/rgbd_frame.hpp"

namespace geomr {

/// The guide of the smoothing stage.
enum class FilterGuide {
  Depth,  ///< self-guided: eps in squared metres
  Color,  ///< grey colour in [0, 1]: eps in squared grey units
};

/// Options of the depth conditioner, one per stage of docs/design.md section 3 (thesis
/// Section 3.1.1).
struct DepthConditionerOptions {
  bool mapToColor = true;  ///< step 1; registered sources (identity, same camera) skip the warp
  DepthMappingOptions mapping;
  /// Step 1: a colour camera with lens distortion is replaced by its pinhole camera (same fx, fy,
  /// cx, cy, no distortion): depth is mapped into it and the colour image is resampled into it
  /// (bilinear), so every later stage sees a pinhole camera (docs/design.md section 3 step 1).
  bool undistort = true;

  bool crop = true;                  ///< step 2
  std::optional<cv::Rect> cropRect;  ///< explicit crop (colour pixels); automatic when unset
  double cropCoverage = 0.98;        ///< automatic crop: share of each border inside the depth FOV

  /// Step 2b: depth discontinuities within a few pixels of a colour edge move onto it
  /// (docs/design.md section 3).
  bool refineEdges = true;
  EdgeRefinementOptions refinement;

  bool fillHoles = true;  ///< step 3
  HoleFillingOptions holes;

  bool smooth = true;  ///< step 4
  GuidedFilterOptions filter{8, 1e-4, 1};
  FilterGuide guide = FilterGuide::Depth;

  void validate() const;  ///< throws PreconditionError on invalid stage options
};

/// Wall-clock milliseconds of each stage of one frame.
struct ConditioningTimings {
  double mapMs = 0.0, cropMs = 0.0, fillMs = 0.0, filterMs = 0.0, totalMs = 0.0;
  double refineMs = 0.0;  ///< step 2b, edge refinement

  ConditioningTimings& operator+=(const ConditioningTimings& o);
  ConditioningTimings operator/(double frames) const;  ///< mean over `frames` frames
};

/// A conditioned frame, everything in the cropped colour camera's pixel grid (the undistorted
/// colour camera's when its lens has distortion and `undistort` is on).
struct ConditionedFrame {
  std::size_t index = 0;
  double timestamp = 0.0;
  cv::Mat depth;  ///< CV_32FC1, metres along the colour camera's optical axis, 0 invalid
  cv::Mat label;  ///< CV_8UC1 DepthLabel (measured, filled, hole, shadow, outside)
  /// CV_8UC3 RGB, cropped: a view of the input frame's colour (shares its pixels), or of its
  /// undistorted copy.
  cv::Mat color;
  CameraIntrinsics intrinsics;  ///< of the cropped (undistorted) colour image
  cv::Rect crop;                ///< the crop in the uncropped colour image
  /// The colour camera's pose (RgbdFrame::colorCameraToWorld()).
  std::optional<RigidTransform> cameraToWorld;
  ConditioningTimings timings;

  /// CV_8UC1: 255 measured, 128 filled, 0 invalid (the `valid_i.png` of `geomr condition`).
  cv::Mat validity() const;
};

/// Runs mapping, cropping, edge refinement, hole filling and guided filtering in that order
/// (docs/design.md section 3 steps 1-4).
///
/// The automatic crop is computed on the first frame and kept for the whole sequence, so every
/// frame of a sequence has the same intrinsics.
class DepthConditioner {
 public:
  explicit DepthConditioner(const DepthConditionerOptions& options = {});

  /// Throws InputError for a frame without depth, with invalid intrinsics, or not registered while
  /// mapping is off; PreconditionError for images out of RgbdFrame's layout (colour CV_8UC3 of
  /// the colour intrinsics' size; depth CV_32FC1 of the depth intrinsics' size, which is the
  /// colour's for a registered frame).
  ConditionedFrame process(const RgbdFrame& frame);

  const DepthConditionerOptions& options() const { return mOptions; }
  /// The crop in use (set by the first frame when automatic).
  const std::optional<cv::Rect>& crop() const { return mCrop; }

 private:
  /// The colour image of the `distorted` camera resampled into its pinhole camera (remap tables
  /// built once per camera).
  cv::Mat undistortColor(const cv::Mat& color, const CameraIntrinsics& distorted);

  DepthConditionerOptions mOptions;
  std::optional<cv::Rect> mCrop;
  CameraIntrinsics mRemapCamera;  ///< the distorted camera the remap tables were built for
  cv::Mat mRemapX, mRemapY;       ///< CV_16SC2 + CV_16UC1 tables of cv::initUndistortRectifyMap
};

}  // namespace geomr
