#pragma once
// Private to geomr_fusion: the grid types and index range of a TsdfVolume (tsdf_volume.cpp) and
// its projective integration, stage by stage in tsdf_integration.cpp (docs/design.md section 5).

#include <cmath>
#include <cstddef>
#include <optional>
#include <vector>

#include <openvdb/openvdb.h>
#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/rigid_transform.hpp"
#include "geomr/fusion/tsdf_volume.hpp"

namespace geomr::tsdf {

using openvdb::Coord;
using FloatTree = openvdb::FloatTree;
using ColorTree = openvdb::Vec3STree;
using FloatLeaf = FloatTree::LeafNodeType;
using ColorLeaf = ColorTree::LeafNodeType;
using MaskTree = openvdb::MaskTree;
constexpr int kLeafDim = FloatLeaf::DIM;  // 8

// The volume's index range. The volume allocates only blocks with |b| <= kMaxBlockIndex on each
// axis (voxels within kMaxVoxelIndex + 7, so at most about kMaxVoxelIndex * voxelSize metres
// from the world origin on each axis: 10.5 km at 1 cm voxels); depth bands outside it are
// skipped before any coordinate becomes an int, rays are clipped to it, and voxel() /
// sampleDistance() report nothing outside it. The limit comes from packCoord() (21 bits per
// axis, voxel coordinates in [-2^20, 2^20)), with a margin of 4 blocks for meshing (one voxel
// layer beyond a block, dirty neighbours one block below) and the rounding of the block walk.
constexpr int kMaxBlockIndex = (1 << 20) / kLeafDim - 4;   // 131068 blocks
constexpr int kMaxVoxelIndex = kMaxBlockIndex * kLeafDim;  // 1048544 voxels
/// Index-space points farther than this on any axis hold no voxel of the volume (the last
/// block's cells end at kMaxVoxelIndex + 7.5); a margin of a few voxels for trilinear reads.
constexpr double kMaxIndexPoint = kMaxVoxelIndex + 2 * kLeafDim;

/// True when every coordinate of index-space point `p` is within `limit` (false for NaN).
template <typename Vec>
inline bool withinRange(const Vec& p, double limit) {
  using Scalar = typename Vec::Scalar;
  return std::abs(p.x()) <= Scalar(limit) && std::abs(p.y()) <= Scalar(limit) &&
         std::abs(p.z()) <= Scalar(limit);
}

/// floor() as an int without a libm call (the baseline x86-64 target has no SSE4.1 roundss).
inline int floorToInt(float x) {
  const int i = static_cast<int>(x);
  return i - (x < static_cast<float>(i));
}

inline int floorToInt(double x) {
  const int i = static_cast<int>(x);
  return i - (x < static_cast<double>(i));
}

/// The trees one frame is fused into (one topology) and the blocks changed since the last mesh
/// (block coordinates: voxel / 8), which integration adds to.
struct IntegrationTarget {
  FloatTree& tsdf;
  FloatTree& weight;
  ColorTree* color;  ///< null without a colour grid
  MaskTree& dirtyBlocks;
};

/// A frame-sized float table with a border of one invalid (NaN) pixel on every side: pixel
/// (u, v) is at (v + 1) * stride + u + 1, so the neighbours of any pixel are in bounds, and so
/// are a few floats past the last row (where the vector lanes past a row's end read).
struct PaddedTable {
  std::vector<float> values;
  int cols = 0, rows = 0;
  std::size_t stride = 0;  ///< cols + 2

  /// Sizes the table for cols x rows, the border NaN; the inside is left as it is when the size
  /// does not change, else NaN too.
  void resize(int cols, int rows);
  float* row(int v) { return values.data() + std::size_t(v + 1) * stride + 1; }
  const float* row(int v) const { return values.data() + std::size_t(v + 1) * stride + 1; }
};

/// Undistorted rays of every pixel of a camera: (x / z, y / z) and |(x / z, y / z, 1)|.
struct RayTable {
  PaddedTable x, y, norm;
};

/// Projective integration of depth frames into a TsdfVolume's trees: finds the blocks the
/// truncation band touches, allocates them, weights the observations and updates every voxel of
/// those blocks (tsdf_integration.cpp). Keeps the ray table of the last intrinsics and the
/// per-frame tables between frames, so one Integrator serves one volume at a time.
class Integrator {
 public:
  /// Fuses one frame whose images, intrinsics and pose the caller has checked (see
  /// TsdfVolume::integrate()). Throws InputError when no depth pixel is valid or none lies
  /// inside the volume's range.
  IntegrationStats integrate(const IntegrationTarget& target, const TsdfVolumeOptions& options,
                             const cv::Mat& depth, const CameraIntrinsics& intrinsics,
                             const RigidTransform& cameraToWorld, const cv::Mat& color);

 private:
  /// The rays of `k`, computed when `k` differs from the last call's intrinsics.
  const RayTable& rayTable(const CameraIntrinsics& k);

  RayTable mRays;
  std::optional<CameraIntrinsics> mRaysFor;  ///< the intrinsics of mRays
  PaddedTable mDepth;                        ///< this frame's depth, metres (NaN border)
  PaddedTable mWeights;                      ///< this frame's observation weights
};

}  // namespace geomr::tsdf
