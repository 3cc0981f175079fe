#pragma once
// Manipulation of real surfaces (docs/design.md section 6, thesis 5.1.5): a heightfield placed on a
// real plane replaces the real depth and normals in its footprint; the camera albedo is kept.

#include <opencv2/core/mat.hpp>

#include <Eigen/Core>

#include "geomr/core/camera.hpp"

namespace geomr {

/// Heightfield profiles over the distance rho from the centre, footprint radius R, height H:
enum class HeightfieldShape {
  Bump,  ///< h = H (1 + cos(pi rho / R)) / 2: smooth (C1) raised cap
  Dent,  ///< the bump with -H: a hollow
  Rock,  ///< the bump with a fixed angular and radial ripple: irregular, still C1 at the rim
};

/// A heightfield on a real plane, all in the OpenCV camera frame of the frame it applies to.
struct Heightfield {
  HeightfieldShape shape = HeightfieldShape::Bump;
  Eigen::Vector3f centre = Eigen::Vector3f::Zero();  ///< on the plane, metres
  Eigen::Vector3f up{0.0f, -1.0f, 0.0f};  ///< unit plane normal pointing out of the surface
  float radius = 0.1f;                    ///< footprint radius R, metres (> 0)
  float height = 0.05f;                   ///< H, metres (> 0; Dent makes it a depth)

  /// Signed height above the plane at in-plane distance rho (metres), 0 outside the footprint.
  float heightAt(float rho, float angle = 0.0f) const;
  /// Unit surface normal at an in-plane offset `d` (metres, perpendicular to `up`) from `centre`.
  Eigen::Vector3f normalAt(const Eigen::Vector3f& d) const;
};

/// Replaces `depth` (CV_32FC1 metres, 0 invalid) and `normals` (CV_32FC3 unit, camera frame) of
/// the pixels whose viewing ray meets the heightfield inside its footprint, unless real geometry
/// stands more than `occluderMargin` metres in front of the hit (a hand over the bump stays) or
/// the real surface lies more than occluderMargin + |height| behind the plane (the footprint
/// reaches past the edge of a table: the floor below keeps its depth).
/// Returns the number of pixels replaced. `mask` (optional, CV_8UC1, sized like depth) gets 255 on
/// those pixels. Throws PreconditionError on size or type mismatches.
int applyHeightfield(const Heightfield& field, const CameraIntrinsics& k, cv::Mat& depth,
                     cv::Mat& normals, cv::Mat* mask = nullptr, float occluderMargin = 0.03f);

}  // namespace geomr
