#pragma once
// The one triangle-mesh type of GeoMR, used by fusion (meshes of the fused surface) and by the
// renderer (virtual objects): procedural primitives and mesh files (OBJ, PLY, glTF).

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace geomr {

/// An indexed triangle mesh, metres, in the frame its producer states (the object frame for
/// virtual objects, the world frame for a fused mesh).
///
/// `indices` holds three entries per triangle, wound counter-clockwise seen from outside, so
/// `(b - a) x (c - a)` points away from the surface. `normals` (unit), `uvs` (rows from the top
/// of the texture) and `colors` (8-bit RGB) are each empty or hold one entry per position. The
/// renderer needs normals and uvs (loadMesh() and the primitives provide both); a fused mesh
/// has positions, colours and indices.
struct Mesh {
  std::vector<Eigen::Vector3f> positions;
  std::vector<Eigen::Vector3f> normals;
  std::vector<Eigen::Vector2f> uvs;
  std::vector<std::array<std::uint8_t, 3>> colors;
  std::vector<std::uint32_t> indices;
  std::string baseColorMap;  ///< texture file named by the mesh file's material, if any

  Eigen::AlignedBox3f bounds() const;
  std::size_t triangleCount() const { return indices.size() / 3; }
  /// The three vertex indices of triangle `t` (< triangleCount()).
  std::array<std::uint32_t, 3> triangle(std::size_t t) const {
    return {indices[3 * t], indices[3 * t + 1], indices[3 * t + 2]};
  }
  bool empty() const { return indices.empty(); }  ///< no triangle
  bool hasNormals() const { return !positions.empty() && normals.size() == positions.size(); }
  bool hasUvs() const { return !positions.empty() && uvs.size() == positions.size(); }
  bool hasColors() const { return !positions.empty() && colors.size() == positions.size(); }

  /// What makes the mesh inconsistent, or an empty string: an attribute that is neither empty
  /// nor one per position, an index count that is not a multiple of 3, an index out of range,
  /// a position, normal or uv that is not finite.
  std::string inconsistency() const;
  /// Throws InputError "WHAT: ..." naming `what` (the file it came from) when inconsistency()
  /// finds something.
  void validate(const std::string& what) const;
};

/// UV sphere centred at the origin.
Mesh makeSphere(float radius, int segments = 96, int rings = 48);
/// Axis-aligned box centred at the origin with edge lengths `size`.
Mesh makeBox(const Eigen::Vector3f& size);
/// Square in the object's x-z plane centred at the origin, normal -y (GeoMR's "up").
Mesh makePlane(const Eigen::Vector2f& size);
/// Torus around the object's y axis.
Mesh makeTorus(float majorRadius, float minorRadius, int segments = 96, int sides = 32);

/// Loads a mesh file for rendering, by extension: `.obj` (Wavefront, triangulated polygons,
/// v/vt/vn), `.ply` (readPly() in ply.hpp), `.gltf` / `.glb` (glTF 2.0: all triangle
/// primitives of the default scene, node transforms applied). Missing normals are computed
/// (area-weighted), missing uvs are 0. Throws InputError naming the file when it is missing,
/// unreadable, malformed, has no triangle or is of an unknown format.
Mesh loadMesh(const std::string& path);

/// Area-weighted vertex normals of `mesh` (replaces `normals`).
void computeVertexNormals(Mesh& mesh);

}  // namespace geomr
