#pragma once
// Plane-blended normals (docs/design.md section 4, thesis Fig. 3.2): per-pixel depth normals are
// blended with the normal of the approximated geometry (a detected plane or a user mesh) they lie
// on.
//
// Conventions: normals CV_32FC3 unit vectors in the camera frame (x right, y down, z forward),
// (0, 0, 0) = invalid or "no reference".

#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/rigid_transform.hpp"
#include "geomr/mesh/mesh.hpp"
#include "geomr/normals/plane_detection.hpp"

namespace geomr {

enum class BlendMode {
  /// The depth normal is kept.
  None,
  /// n = normalize(w n_ref + (1 - w) n_depth) with w = max(0, dot(n_depth, n_ref))^exponent:
  /// normals that agree with the reference snap to it, real structure keeps its direction.
  AngleWeighted,
  /// Reoriented Normal Mapping (Barre-Brisebois and Hill 2012) with the reference as the base
  /// and the depth normal as detail: the detail is taken relative to the local mean normal (box
  /// window of `rnmRadius`), i.e. the depth normal is rotated by the shortest arc that takes the
  /// local mean onto the reference. Low-frequency orientation comes from the reference,
  /// high-frequency detail from the depth.
  Rnm,
};

struct NormalBlendingOptions {
  BlendMode mode = BlendMode::AngleWeighted;
  float exponent = 12.0f;  ///< AngleWeighted: > 0; higher keeps more structure
  int rnmRadius = 7;       ///< Rnm: pixels, 1..31
  /// PlaneBlendedNormals: plane pixels within this many pixels of a depth edge snap to their
  /// plane (-1: the normals' support, radius + smoothing; 0: off).
  int snapNearEdges = -1;

  void validate() const;  ///< throws PreconditionError
};

/// Blends `normals` with `reference` (both CV_32FC3, same size) where both are valid; elsewhere
/// the depth normal is returned unchanged. The result is unit length and keeps zeros where
/// `normals` has zeros. Throws PreconditionError for mismatched inputs or bad options.
cv::Mat blendNormals(const cv::Mat& normals, const cv::Mat& reference,
                     const NormalBlendingOptions& options = {});

/// The same with the reference given as plane labels (CV_32SC1 indices into `planes`, -1 none,
/// as PlaneDetection holds them): saves building the reference image. Where `snap` (CV_8UC1,
/// optional) is set, a labelled pixel takes its plane's normal outright: used for pixels whose
/// depth normal mixes surfaces (depthEdgeMask()), which the angle weight cannot tell from shape.
cv::Mat blendNormals(const cv::Mat& normals, const cv::Mat& labels,
                     const std::vector<Plane>& planes, const NormalBlendingOptions& options = {},
                     const cv::Mat& snap = {});

/// A triangle mesh approximating real geometry (e.g. a low-polygon proxy of a table).
/// Reference normals of a low-polygon proxy mesh for blendNormals() (positions in metres, in the
/// frame `cameraToWorld` maps into; its normals and uvs are not used, so a loadMesh() file
/// serves): the mesh is rasterised into the camera (z-buffered, pinhole model of `k` without
/// distortion) and each pixel whose measured depth lies within `maxDistance` metres of the mesh
/// surface along the ray gets the face normal, oriented towards the camera; other pixels get
/// (0, 0, 0). `cameraToWorld` places the camera in the mesh's frame (identity: the mesh is given
/// in the camera frame). Throws PreconditionError for an inconsistent mesh (Mesh::inconsistency).
cv::Mat proxyMeshNormalImage(const Mesh& mesh, const cv::Mat& depth, const CameraIntrinsics& k,
                             const RigidTransform& cameraToWorld, double maxDistance = 0.02);

}  // namespace geomr
