#pragma once
// Private to geomr_fusion: trilinear reads of a TsdfVolume's trees and its ray cast
// (tsdf_raycast.cpp; docs/design.md section 5).

#include <openvdb/openvdb.h>
#include <Eigen/Core>

#include "geomr/core/camera.hpp"
#include "geomr/core/rigid_transform.hpp"
#include "geomr/fusion/tsdf_volume.hpp"
#include "tsdf_integration.hpp"

namespace geomr::tsdf {

/// Trilinear reads of the distance field through cached accessors (one reader per thread).
/// Points are in voxel index space (voxel (i, j, k) centred at (i, j, k)).
class TrilinearReader {
 public:
  /// Voxels of weight below `minWeight` count as unobserved (0: every observed voxel counts).
  TrilinearReader(const FloatTree& tsdf, const FloatTree& weight, float minWeight);

  /// Trilinear signed distance (metres) at `p`; false unless all 8 surrounding voxels are
  /// observed with weight >= minWeight.
  bool distance(const Eigen::Vector3d& p, float& f);
  /// As distance(), and `grad` the gradient of the trilinear cell (metres per voxel).
  bool distance(const Eigen::Vector3d& p, float& f, Eigen::Vector3f& grad);

 private:
  /// The 8 corner distances of the cell with lower corner `base`; false unless all observed.
  bool corners(const Coord& base, float v[2][2][2]);

  openvdb::tree::ValueAccessor<const FloatTree> mTsdf, mWeight;
  float mMinWeight;
  /// The block of the last cell read (values null where it is not allocated; weights null
  /// without a weight threshold).
  struct CachedBlock {
    Coord origin = Coord::max();
    const float* values = nullptr;
    const openvdb::util::NodeMask<3>* mask = nullptr;
    const float* weights = nullptr;
  } mCached;
};

/// The trees and settings a ray cast reads.
struct RayCastGrids {
  const FloatTree& tsdf;
  const FloatTree& weight;
  const ColorTree* color;  ///< null without colour
  double voxelSize;        ///< metres
  double truncation;       ///< metres
  float minWeight;
};

/// TsdfVolume::rayCast() once its arguments are checked: per pixel, the blocks along the ray that
/// can hold a crossing by OpenVDB's hierarchical DDA (math::VolumeHDDA over a mask tree of them),
/// a march within them, and the zero crossing refined by regula falsi.
RayCastResult rayCast(const RayCastGrids& grids, const CameraIntrinsics& intrinsics,
                      const RigidTransform& cameraToWorld, const RayCastOptions& options);

}  // namespace geomr::tsdf
