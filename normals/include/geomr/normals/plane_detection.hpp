#pragma once
// Plane detection in an organised depth image (docs/design.md section 4): PCL's organised
// multi-plane segmentation finds connected planar regions, coplanar regions are merged, each plane
// is refined by a robust point-to-plane fit (Ceres) and every pixel close to a plane is labelled
// with it.
//
// Conventions: metres, OpenCV camera frame (x right, y down, z forward). A plane is the set of
// points p with dot(normal, p) + offset = 0, `normal` a unit vector oriented towards the camera,
// so `offset` > 0 is the distance of the camera centre from the plane.

#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/rigid_transform.hpp"

namespace geomr {

/// An infinite plane with the statistics of the pixels that support it.
struct Plane {
  Eigen::Vector3d normal{0.0, 0.0, -1.0};   ///< unit, towards the camera (camera frame)
  double offset = 0.0;                      ///< metres; dot(normal, p) + offset = 0 on the plane
  int id = -1;                              ///< stable across frames when tracked (PlaneTracker)
  std::size_t inliers = 0;                  ///< labelled pixels
  Eigen::Vector3d centroid{0.0, 0.0, 0.0};  ///< metres, camera frame, mean of the inlier points
  double rmsDistance = 0.0;                 ///< metres, RMS point-to-plane distance of the inliers

  /// Signed distance of `p` (metres, camera frame) from the plane, positive on the camera side.
  double distance(const Eigen::Vector3d& p) const { return normal.dot(p) + offset; }
  /// The same plane in another frame: `transform` maps this plane's frame to the other one
  /// (e.g. camera-to-world). `centroid` moves along; the normal keeps its orientation.
  Plane transformed(const RigidTransform& transform) const;
};

/// Robust loss of the point-to-plane refinement.
enum class RobustLoss { Huber, Cauchy, None };

/// Options of detectPlanes(). Distances in metres, angles in degrees.
struct PlaneDetectionOptions {
  /// Segmentation runs on every `downsample`-th pixel of every `downsample`-th row (labels are
  /// then assigned at full resolution), with PCL integral-image normals (AVERAGE_3D_GRADIENT,
  /// depth-dependent smoothing over `normalSmoothing` pixels of the subsampled image): the
  /// region growing needs normals far less noisy than per-pixel ones of Kinect depth.
  int downsample = 2;
  float normalSmoothing = 10.0f;

  /// Region growing (pcl::OrganizedMultiPlaneSegmentation): neighbours join a region when their
  /// normals differ by less than `angularThresholdDeg` and their plane offsets by less than
  /// `distanceThreshold` (scaled with depth by PCL's depth-dependent comparator).
  double angularThresholdDeg = 5.0;
  double distanceThreshold = 0.02;
  std::size_t minInliers = 3000;  ///< full-resolution pixels (640 x 480; scale with the area)
  double maxCurvature = 0.001;    ///< PCL curvature limit of a planar region

  /// Regions whose planes differ by less than these are merged (one table split by an object).
  double mergeAngleDeg = 4.0;
  double mergeDistance = 0.03;

  /// Robust refinement: minimise sum rho(distance^2) over up to `refineSamples` inliers.
  bool refine = true;
  RobustLoss loss = RobustLoss::Huber;
  double lossScale = 0.01;  ///< metres: the distance where the loss turns robust
  int refineSamples = 4000;

  /// Labelling: a pixel belongs to the nearest plane within labelBase + labelPerMetre2 * z^2
  /// (z its depth), which follows the quadratic axial noise of Kinect depth.
  double labelBase = 0.008;
  double labelPerMetre2 = 0.004;

  std::size_t maxPlanes = 16;  ///< the largest planes are kept

  void validate() const;  ///< throws PreconditionError for out-of-range options
};

/// Planes of one frame and the per-pixel labels.
struct PlaneDetection {
  std::vector<Plane> planes;  ///< sorted by inlier count, largest first
  cv::Mat labels;             ///< CV_32SC1: index into `planes`, -1 for no plane
  double detectMs = 0.0;      ///< wall clock of the segmentation + refinement
  double labelMs = 0.0;       ///< wall clock of the labelling
};

/// Detects the planes of `depth`.
///
/// `depth`: CV_32FC1 metres, 0 invalid, undistorted, the size of `k`. Returns no planes (all
/// labels -1) when nothing planar is large enough; that is not an error.
/// Throws PreconditionError for bad images or options (as estimateNormals()).
PlaneDetection detectPlanes(const cv::Mat& depth, const CameraIntrinsics& k,
                            const PlaneDetectionOptions& options = {});

/// Fits a plane to `points` (metres) by robust non-linear least squares on the point-to-plane
/// distance (Ceres, the normal on the unit sphere manifold), starting from `initial`. The normal
/// keeps the orientation of `initial`. Returns `initial` unchanged for fewer than 3 points.
Plane refinePlane(const std::vector<Eigen::Vector3f>& points, const Plane& initial, RobustLoss loss,
                  double lossScale);

/// Total least-squares plane of `points` (PCA), oriented towards the camera. Throws InputError
/// for fewer than 3 points or collinear points.
Plane fitPlaneLeastSquares(const std::vector<Eigen::Vector3f>& points);

/// Labels each valid pixel of `depth` with the nearest plane within the options' distance band;
/// updates the planes' inlier counts, centroids and RMS distances. Returns CV_32SC1 labels.
/// With `refitted`, also returns per plane the least-squares plane of its labelled pixels, with
/// Huber weights (scale lossScale / 2) on their distance to the input plane: one reweighted
/// least-squares step (the input plane where fewer than 3 pixels or a degenerate set were
/// labelled). Centroids are the weighted means.
cv::Mat labelPlanes(const cv::Mat& depth, const CameraIntrinsics& k, std::vector<Plane>& planes,
                    const PlaneDetectionOptions& options = {},
                    std::vector<Plane>* refitted = nullptr);

/// Per-pixel reference normals of labelled planes: CV_32FC3, the plane normal where `labels`
/// names a plane, (0, 0, 0) elsewhere (the input of blendNormals()).
cv::Mat planeNormalImage(const cv::Mat& labels, const std::vector<Plane>& planes);

}  // namespace geomr
