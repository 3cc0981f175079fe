#pragma once
// The normals stage of the pipeline (docs/design.md section 4) in one object: per-pixel normals of
// the conditioned depth, planes tracked over the sequence, and the depth normals blended with them.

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

/// Runs estimateNormals(), a PlaneTracker and blendNormals() frame after frame.
class PlaneBlendedNormals {
 public:
  explicit PlaneBlendedNormals(const PlaneBlendedNormalsOptions& options = {});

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
  PlaneBlendedNormalsOptions mOptions;
  PlaneTracker mTracker;
};

}  // namespace geomr
