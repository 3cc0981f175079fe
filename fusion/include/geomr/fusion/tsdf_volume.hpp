#pragma once
// Sparse truncated signed distance fusion on OpenVDB (docs/design.md section 5).
//
// The volume keeps three OpenVDB grids of one topology (leaf nodes of 8^3 voxels, "blocks"):
// signed distance (float, metres, positive in front of the surface), weight (float) and,
// optionally, colour (float RGB). Voxel (i, j, k) has its centre at world (i, j, k) * voxelSize.
// A voxel is *observed* when it is active in the grids (weight > 0). Memory grows with the
// observed surface band, not with the bounding box of the scene. The volume covers voxel indices
// up to about 2^20 (1048544, tsdf_volume.cpp) from the origin on each axis, i.e. 1048544 *
// voxelSize metres (10.5 km at 1 cm voxels): depth beyond it is skipped and nothing is observed
// there.
//
// Integration is projective (Curless & Levoy 1996; Newcombe et al., KinectFusion 2011): every
// voxel of every block that the truncation band around the measured surface touches is projected
// into the depth image; its signed distance is measured along the pixel's ray,
// sdf = (d - z) * |(x/z, y/z, 1)|, truncated to [-trunc, trunc] (voxels more than trunc behind the
// surface are left alone) and averaged with weight cos^2(angle between ray and surface) per
// frame (1 without angleWeighting, as Open3D does) up to maxWeight.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/rigid_transform.hpp"
#include "geomr/mesh/mesh.hpp"

namespace geomr {

/// Options of a TsdfVolume. All lengths in metres.
struct TsdfVolumeOptions {
  double voxelSize = 0.01;   ///< edge of one voxel
  double truncation = 0.04;  ///< half width of the band around the surface (>= 2 voxels)
  float maxWeight = 128.0f;  ///< cap of the per-voxel weight (at most 1 per observation); > 0
  bool color = true;         ///< keep a per-voxel RGB colour
  /// Voxels with weight below this are skipped by extractMesh() and rayCast(), and removed by
  /// prune(). 0 uses every observed voxel.
  float minWeight = 0.0f;
  double minDepth = 0.1;  ///< depth measurements nearer than this are ignored
  double maxDepth = 4.0;  ///< depth measurements farther than this are ignored
  /// Look depth up bilinearly between the 4 pixels around a voxel's projection when they are all
  /// valid and within truncation / 2 of each other (else the nearest pixel, as Open3D and
  /// KinectFusion do). Costs about a third more per voxel; removes the pixel staircase from the
  /// fused surface (zero crossing error on an analytic sphere: see the tests).
  bool interpolateDepth = true;
  /// Weight each observation by cos^2 of the angle between the pixel's ray and the surface
  /// normal estimated from the depth image (at least 0.05), instead of 1. Grazing observations
  /// bias a projective TSDF outwards at silhouettes; see tsdf_volume.cpp.
  bool angleWeighting = true;

  /// Throws PreconditionError naming the option unless every value is finite and in range:
  /// voxelSize in [1e-4, 10] m, 2 voxels <= truncation <= 64 voxels, maxWeight > 0,
  /// 0 <= minWeight <= maxWeight, 0 <= minDepth < maxDepth.
  void validate() const;
};

/// What one integrate() call did.
struct IntegrationStats {
  std::size_t validPixels = 0;  ///< depth pixels inside [minDepth, maxDepth]
  std::size_t blocks = 0;       ///< blocks (8^3 voxel leaves) the band touched
  std::size_t newBlocks = 0;    ///< of which allocated by this frame
  double allocateMs = 0.0;      ///< finding and allocating the touched blocks
  double updateMs = 0.0;        ///< updating their voxels
  double totalMs = 0.0;
};

/// Size of the volume in memory.
struct TsdfMemoryStats {
  std::size_t blocks = 0;        ///< allocated leaf nodes of the distance grid
  std::size_t activeVoxels = 0;  ///< observed voxels
  std::size_t bytes = 0;         ///< all grids (OpenVDB memUsage()), bytes
};

/// Depth and normals of the fused surface seen from a camera.
struct RayCastResult {
  cv::Mat depth;    ///< CV_32FC1, metres along the optical axis, 0 where no surface is hit
  cv::Mat normals;  ///< CV_32FC3 unit normals in the camera frame facing the camera, 0 where none
  cv::Mat color;    ///< CV_8UC3 RGB of the surface (empty without colour), 0 where none
};

/// Options of TsdfVolume::rayCast().
struct RayCastOptions {
  double minDepth = 0.1;  ///< metres along the optical axis where rays start
  double maxDepth = 8.0;  ///< metres along the optical axis where rays give up
  bool color = true;      ///< fill RayCastResult::color (when the volume has colour)
};

/// A sparse TSDF volume on OpenVDB grids. Not copyable; movable. integrate(), prune() and
/// extractMesh() must not run concurrently with each other or with rayCast() on one volume;
/// each uses TBB internally (the task arena of the caller).
class TsdfVolume {
 public:
  /// Throws PreconditionError when `options` are invalid.
  explicit TsdfVolume(const TsdfVolumeOptions& options = {});
  ~TsdfVolume();
  TsdfVolume(TsdfVolume&&) noexcept;
  TsdfVolume& operator=(TsdfVolume&&) noexcept;
  TsdfVolume(const TsdfVolume&) = delete;
  TsdfVolume& operator=(const TsdfVolume&) = delete;

  const TsdfVolumeOptions& options() const;

  /// Fuses one depth image taken by a camera with `intrinsics` at pose `cameraToWorld`.
  /// - `depth`: CV_32FC1, metres along the optical axis, intrinsics.width x intrinsics.height;
  ///   0 or NaN is invalid.
  /// - `color`: empty, or CV_8UC3 RGB of the same size registered to the depth (same camera).
  /// Throws PreconditionError when the depth is empty or of the wrong type or size, or the
  /// colour does not match (requireImage); InputError when the depth has no valid pixel in
  /// [minDepth, maxDepth] or none whose band lies inside the volume's range (a pixel's band
  /// outside it is skipped), when the intrinsics are invalid, or when the pose is not finite or
  /// not rigid (|R^T R - I| or |det R - 1| above 1e-3).
  IntegrationStats integrate(const cv::Mat& depth, const CameraIntrinsics& intrinsics,
                             const RigidTransform& cameraToWorld, const cv::Mat& color = {});

  /// Removes voxels whose weight is below options().minWeight (nothing when it is 0) and frees
  /// blocks left without an observed voxel. Returns the number of voxels removed.
  std::size_t prune();

  /// Ray casts the zero crossing of the distance field into a camera with `intrinsics` at
  /// pose `cameraToWorld`: the first crossing from positive to negative along each pixel's
  /// ray through voxels of weight >= minWeight, refined by linear interpolation of trilinear
  /// samples (a ray that meets the negative side of a band first, the back of a surface, has no
  /// hit). Empty space is skipped by block (docs/design.md section 5, "Ray cast"). Normals are the
  /// normalised gradient of the trilinear field, colour that of the nearest voxel. Any resolution:
  /// pass `intrinsics.scaled(s)` for a reduced view. Rays are clipped to the volume's range.
  /// Throws InputError for invalid intrinsics or pose.
  RayCastResult rayCast(const CameraIntrinsics& intrinsics, const RigidTransform& cameraToWorld,
                        const RayCastOptions& options = {}) const;

  /// The zero level set as a triangle mesh by marching cubes (Lorensen & Cline 1987, Bourke's
  /// tables) over cubes whose 8 corners are observed with weight >= minWeight. Cubes with a sign
  /// change from a corner clamped to +truncation to one below -truncation / 2 are skipped: such
  /// a sign change sits between free space and the inside of a band (an occlusion edge), not on
  /// a surface.
  /// The mesh is in the world frame, metres, with positions, indices and (when the volume has
  /// colour) interpolated per-vertex colours; no normals or uvs. Vertices are shared between
  /// triangles (the mesh is watertight where the surface was seen all around).
  ///
  /// Incremental: the triangles of each block are kept between calls and only blocks changed
  /// since the last call (and their neighbours) are meshed again.
  Mesh extractMesh();

  /// Signed distance (metres) and weight of the voxel nearest to `world` (metres); nullopt when
  /// that voxel is not observed (always outside the volume's range, or for a non-finite point).
  std::optional<std::pair<float, float>> voxel(const Eigen::Vector3d& world) const;
  /// Trilinear signed distance at `world`; nullopt unless all 8 surrounding voxels are observed
  /// with weight >= minWeight.
  std::optional<float> sampleDistance(const Eigen::Vector3d& world) const;

  TsdfMemoryStats memoryStats() const;
  std::size_t framesIntegrated() const;

  /// Writes the grids ("tsdf", "weight" and "color") to an OpenVDB file (atomic). Throws
  /// InputError when writing fails.
  void writeVdb(const std::string& path) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> mImpl;
};

}  // namespace geomr
