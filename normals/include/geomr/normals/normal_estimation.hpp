#pragma once
// Per-pixel surface normals of a depth image (docs/design.md section 4: plane-blended normals,
// first stage).
//
// Conventions (README): metres, OpenCV camera frame (x right, y down, z forward), depth CV_32FC1
// in metres along the optical axis with 0 = invalid, normals CV_32FC3 unit vectors in the camera
// frame with (0, 0, 0) = invalid.

#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"

namespace geomr {

/// How estimateNormals() computes a normal from the back-projected neighbourhood of a pixel.
enum class NormalMethod {
  /// Cross product of the vertical and horizontal central differences of the back-projected
  /// points `radius` pixels apart (one-sided where one side is gated). Exact on planes, O(1) per
  /// pixel whatever the radius; a longer baseline averages more depth noise away.
  CentralDifference,
  /// Least-squares plane (PCA: eigenvector of the smallest eigenvalue of the covariance) of the
  /// points of the (2 radius + 1)^2 window that are not gated from the centre.
  LeastSquares,
};

/// Options of estimateNormals().
///
/// Depth discontinuities are gated with the depth-dependent threshold of PEAC (Feng, Taguchi and
/// Kamat, "Fast plane extraction in organized point clouds using agglomerative hierarchical
/// clustering", ICRA 2014, which follows the quadratic noise of Kinect depth, Khoshelham and
/// Elberink 2012, linearised here): a neighbour q of a centre p with depth z_p takes part only
/// when z_q > 0 and |z_q - z_p| <= jumpBase + jumpPerMetre * z_p (metres) per pixel between them.
struct NormalEstimationOptions {
  NormalMethod method = NormalMethod::CentralDifference;
  /// Pixels: the LeastSquares window radius, the CentralDifference step (1..15). Neighbours r
  /// pixels away are gated with r times the threshold below.
  int radius = 3;
  /// CentralDifference: box half-size (pixels, 0..15) over which the back-projected points are
  /// averaged before differencing (0: none). Pixels whose window straddles a depth jump use their
  /// own point.
  int smoothing = 3;
  float jumpBase = 0.02f;      ///< metres, > 0
  float jumpPerMetre = 0.04f;  ///< metres of threshold per metre of depth, >= 0

  /// Throws PreconditionError for an unknown method, a radius outside 1..15, or thresholds that
  /// are not finite or out of range.
  void validate() const;
};

/// Unit normals of `depth`, oriented towards the camera (dot(n, point) < 0, so n.z < 0 for a
/// surface facing the camera), (0, 0, 0) where the depth is invalid (0 or not finite), where the
/// centre has too few neighbours that are not gated (fewer than one horizontal and one vertical
/// for CentralDifference, a degenerate window for LeastSquares).
///
/// `depth`: CV_32FC1 metres, the size of `k`. It is back-projected with the pinhole model of `k`
/// without distortion: undistorted (conditioned) depth is expected, and intrinsics with
/// distortion are refused. Rows run in parallel (cv::parallel_for_).
///
/// Throws PreconditionError for an empty depth, a type other than CV_32FC1, a size other than
/// k's, intrinsics with distortion or invalid options; InputError for invalid intrinsics
/// (CameraIntrinsics::validate).
cv::Mat estimateNormals(const cv::Mat& depth, const CameraIntrinsics& k,
                        const NormalEstimationOptions& options = {});

/// CV_8UC1 mask, 255 within `radius` pixels (square window) of a depth discontinuity: a pair of
/// horizontally or vertically adjacent pixels, both valid, differing by more than the options'
/// jump threshold, or a valid pixel next to an invalid one. There the normals of
/// estimateNormals() mix surfaces (their support reaches radius + smoothing pixels).
cv::Mat depthEdgeMask(const cv::Mat& depth, const NormalEstimationOptions& options, int radius);

}  // namespace geomr
