#pragma once
// Triangle meshes of virtual objects: procedural primitives and OBJ / PLY / glTF files.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace geomr {

/// An indexed triangle mesh in its object frame (metres). `normals` and `uvs` are per vertex
/// (same length as `positions`); `indices` holds three entries per triangle.
struct Mesh {
  std::vector<Eigen::Vector3f> positions;
  std::vector<Eigen::Vector3f> normals;
  std::vector<Eigen::Vector2f> uvs;
  std::vector<std::uint32_t> indices;
  std::string baseColorMap;  ///< texture file named by the mesh file's material, if any

  Eigen::AlignedBox3f bounds() const;
  std::size_t triangleCount() const { return indices.size() / 3; }
  /// Throws InputError naming `what` unless sizes match, indices are in range and values finite.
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

/// Loads a mesh file by extension: `.obj` (Wavefront, triangulated polygons, v/vt/vn), `.ply`
/// (ASCII or binary little-endian, vertex x y z [nx ny nz] [u v | s t], face lists), `.gltf` /
/// `.glb` (glTF 2.0: all triangle primitives of the default scene, node transforms applied).
/// Missing normals are computed (area-weighted). Throws InputError naming the file when it is
/// missing, unreadable, malformed or of an unknown format.
Mesh loadMesh(const std::string& path);

/// Area-weighted vertex normals of `mesh` (replaces `normals`).
void computeVertexNormals(Mesh& mesh);

}  // namespace geomr
