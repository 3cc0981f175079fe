#pragma once
// The normals stage of the pipeline (docs/design.md section 4) in one object: per-pixel normals of
// the conditioned depth, planes tracked over the sequence, and the depth normals blended with them.

#include <memory>
#include <optional>

#include <opencv2/core/mat.hpp>

#include "geomr/normals/normal_blending.hpp"
#include "geomr/normals/normal_estimation.hpp"
#include "geomr/normals/plane_tracker.hpp"

namespace geomr {

struct PlaneBlendedNormalsOptions {
  NormalEstimationOptions normals;
  PlaneTrackerOptions planes;
  NormalBlendingOptions blending;
};

/// Runs estimateNormals(), a PlaneTracker and blendNormals() frame after frame. Buffers are kept
/// between frames: a frame's normal images reuse the memory of an earlier Result once the caller
/// holds no copy of it (results the caller keeps are never written to).
class PlaneBlendedNormals {
 public:
  explicit PlaneBlendedNormals(const PlaneBlendedNormalsOptions& options = {});
  /// A copy has the tracker's state and buffers of its own.
  PlaneBlendedNormals(const PlaneBlendedNormals& other);
  PlaneBlendedNormals& operator=(const PlaneBlendedNormals& other);
  PlaneBlendedNormals(PlaneBlendedNormals&&) noexcept;
  PlaneBlendedNormals& operator=(PlaneBlendedNormals&&) noexcept;
  ~PlaneBlendedNormals();

  struct Result {
    cv::Mat normals;        ///< CV_32FC3 blended normals, camera frame, zeros invalid
    cv::Mat depthNormals;   ///< CV_32FC3 normals of the depth before blending
    PlaneDetection planes;  ///< tracked planes of this frame (camera frame) and labels
    double normalsMs = 0.0, planesMs = 0.0, blendMs = 0.0;  ///< wall clock per stage
  };

  /// `depth` CV_32FC1 metres (conditioned, undistorted), `k` its intrinsics, `cameraToWorld`
  /// its pose if known (poses let planes persist across the sequence). Throws as the stages do.
  Result process(const cv::Mat& depth, const CameraIntrinsics& k,
                 const std::optional<RigidTransform>& cameraToWorld = std::nullopt);

  const PlaneBlendedNormalsOptions& options() const { return mOptions; }

 private:
  struct Workspace;  ///< buffers kept between frames (plane_blended_normals.cpp)

  /// Plane pixels near depth edges that snap to their plane (see NormalBlendingOptions), into
  /// `snap` (empty when snapping is off).
  void snapMask(const cv::Mat& depth, const CameraIntrinsics& k, const PlaneDetection& planes,
                cv::Mat& snap) const;

  PlaneBlendedNormalsOptions mOptions;
  PlaneTracker mTracker;
  std::unique_ptr<Workspace> mWorkspace;
};

}  // namespace geomr
