#pragma once
// Reference normal estimators from PCL and OpenCV (contrib rgbd), wrapped in GeoMR's conventions
// so that estimateNormals() can be compared with and timed against them. PCL stays private.

#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"

namespace geomr {

enum class BaselineNormalMethod {
  /// pcl::IntegralImageNormalEstimation, COVARIANCE_MATRIX (Holzer et al., "Adaptive neighborhood
  /// selection for real-time surface normal estimation from organized point cloud data using
  /// integral images", IROS 2012).
  PclCovariance,
  /// pcl::IntegralImageNormalEstimation, AVERAGE_3D_GRADIENT (same paper).
  PclAverage3DGradient,
  /// cv::rgbd::RgbdNormals FALS (Badino et al., "Fast and accurate computation of surface normals
  /// from range images", ICRA 2011).
  OpenCvFals,
  /// cv::rgbd::RgbdNormals SRI (spherical range image, same paper).
  OpenCvSri,
};

/// Normals of `depth` by a reference implementation, in estimateNormals()'s convention: CV_32FC3
/// unit vectors in the camera frame oriented towards the camera, (0, 0, 0) where the reference
/// gives none (NaN).
///
/// PCL: organised pcl::PointXYZ cloud (NaN for invalid depth), setMaxDepthChangeFactor(0.02),
/// setNormalSmoothingSize(windowSize), depth-dependent smoothing on. OpenCV: CV_32FC3 points from
/// cv::rgbd::depthTo3d (metres, NaN for invalid), window size windowSize.
///
/// `depth`: CV_32FC1 metres (0 invalid), the size of `k`, undistorted (no distortion in `k`).
/// `windowSize`: pixels; 1, 3, 5 or 7 (OpenCV's limits, used for both).
/// Throws as estimateNormals() does, and PreconditionError for another window size.
cv::Mat estimateNormalsBaseline(const cv::Mat& depth, const CameraIntrinsics& k,
                                BaselineNormalMethod method, int windowSize = 7);

}  // namespace geomr
